// Backlash compensation: sign model (Eq. 5.10) and smooth model (Eq. 8.64,
// our continuous reading) at reversals.
#include <cmath>

#include "check.h"
#include "core/backlash.h"

using turbot::core::BacklashCompensator;
using turbot::core::BacklashMode;
using turbot::core::BacklashParams;

namespace {

BacklashParams params(BacklashMode mode) {
  BacklashParams p;
  p.mode = mode;
  p.lambda_pos_mm = 0.020f;
  p.lambda_neg_mm = 0.030f;
  return p;
}

void test_sign_model() {
  BacklashCompensator b;
  const BacklashParams p = params(BacklashMode::kSign);
  CHECK_NEAR(b.update(p, 0.0f, 0.0f), 0.0f, 0.0f);  // no motion yet: no side known
  CHECK_NEAR(b.update(p, 0.001f, 1.0f), 0.020f, 0.0f);
  CHECK_NEAR(b.update(p, 0.5f, 1.0f), 0.020f, 0.0f);
  // Stopping keeps the slack on the side it was taken up.
  CHECK_NEAR(b.update(p, 0.5f, 0.0f), 0.020f, 0.0f);
  // Reversal: lambda sgn(q_dot) jumps to -lambda- at once.
  CHECK_NEAR(b.update(p, 0.499f, -1.0f), -0.030f, 0.0f);
  CHECK_EQ(b.direction(), -1);
  CHECK_NEAR(b.reversal_mm(), 0.5f, 0.0f);  // the last sample before the reversal
  CHECK_NEAR(b.update(p, 0.2f, 0.0f), -0.030f, 0.0f);
  // Mode 0 is off whatever the motion.
  const BacklashParams off = params(BacklashMode::kOff);
  CHECK_NEAR(b.update(off, 0.3f, 1.0f), 0.0f, 0.0f);
}

// Eq. 8.64 as printed, + branch, with d = s - s_check >= 0.
float eq864_pos(const BacklashParams& p, float d) {
  return p.lambda_pos_mm + std::exp(-p.a1_per_mm * d) -
         (1.0f + p.lambda_pos_mm) * std::exp(-p.a2_per_mm * d);
}

void test_smooth_model_first_motion_is_eq864() {
  // From rest with nothing taken up (offset 0 at the "reversal"), our reading
  // is Eq. 8.64 verbatim, here with a1 != a2 to exercise both exponents.
  BacklashCompensator b;
  BacklashParams p = params(BacklashMode::kSmooth);
  p.a1_per_mm = 400.0f;
  p.a2_per_mm = 250.0f;
  b.update(p, 1.0f, 0.0f);
  for (int k = 0; k <= 40; ++k) {
    const float s = 1.0f + 0.001f * static_cast<float>(k);
    const float got = b.update(p, s, 1.0f);
    CHECK_NEAR(got, eq864_pos(p, s - 1.0f), 2e-6f);
  }
}

void test_smooth_model_reversal() {
  BacklashCompensator b;
  const BacklashParams p = params(BacklashMode::kSmooth);  // a = 300 / mm
  // Long forward motion: tends to +lambda+.
  float s = 0.0f;
  float offset = 0.0f;
  for (int k = 0; k < 200; ++k) {
    s += 0.001f;
    offset = b.update(p, s, 1.0f);
  }
  CHECK_NEAR(offset, 0.020f, 1e-6f);
  // Reverse in 1 um steps: continuous at the reversal (the first step moves
  // the offset by at most span * a * ds), monotone, tends to -lambda-.
  const float before = offset;
  const float ds = 0.001f;
  const float span = 0.020f + 0.030f;
  float max_jump = 0.0f;
  bool monotone = true;
  float previous = before;
  for (int k = 0; k < 100; ++k) {
    s -= ds;
    offset = b.update(p, s, -1.0f);
    max_jump = std::fmax(max_jump, std::fabs(offset - previous));
    monotone = monotone && offset <= previous + 1e-7f;
    previous = offset;
    if (k == 0) {
      // s_check is the last forward sample, so one step back has d = ds:
      // exactly lambda_c - span (1 - e^{-a ds}).
      CHECK_NEAR(b.reversal_mm(), s + ds, 1e-7f);
      CHECK_NEAR(offset, before - span * (1.0f - std::exp(-300.0f * ds)), 1e-6f);
    }
  }
  CHECK(max_jump <= span * 300.0f * ds * 1.001f);
  CHECK(monotone);
  CHECK_NEAR(offset, -0.030f, 1e-6f);
  CHECK_EQ(b.direction(), -1);

  // A reversal in the middle of a transition starts from where it was.
  s += 0.0f;
  BacklashCompensator c;
  c.update(p, 0.0f, 1.0f);
  const float mid = c.update(p, 0.002f, 1.0f);  // partway to +lambda+
  CHECK(mid > 0.0f && mid < 0.020f);
  const float after = c.update(p, 0.002f - 1e-6f, -1.0f);
  CHECK(std::fabs(after - mid) < 1e-4f);

  // The sign model at the same reversal jumps by the full span.
  BacklashCompensator d;
  const BacklashParams ps = params(BacklashMode::kSign);
  d.update(ps, 0.0f, 1.0f);
  const float sign_before = d.update(ps, 0.1f, 1.0f);
  const float sign_after = d.update(ps, 0.1f - 1e-6f, -1.0f);
  CHECK_NEAR(sign_before - sign_after, span, 1e-7f);
}

void test_mode_switch_at_run_time() {
  // The direction is tracked while off, so switching on mid-motion uses the
  // true direction at once.
  BacklashCompensator b;
  BacklashParams p = params(BacklashMode::kOff);
  b.update(p, 0.0f, -1.0f);
  CHECK_NEAR(b.update(p, -0.1f, -1.0f), 0.0f, 0.0f);
  p.mode = BacklashMode::kSign;
  CHECK_NEAR(b.update(p, -0.2f, -1.0f), -0.030f, 0.0f);
}

}  // namespace

int main() {
  test_sign_model();
  test_smooth_model_first_motion_is_eq864();
  test_smooth_model_reversal();
  test_mode_switch_at_run_time();
  return check::finish("test_core_backlash");
}
