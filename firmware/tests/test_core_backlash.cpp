// Backlash compensation: sign model (Eq. 5.10) and smooth model (Eq. 8.64,
// our continuous reading) at reversals.
#include <cmath>
#include <initializer_list>

#include "check.h"
#include "core/backlash.h"

using turbot::core::BacklashCompensator;
using turbot::core::BacklashMode;
using turbot::core::BacklashParams;
using turbot::core::BacklashSlew;
using turbot::core::kBacklashSlewFloor;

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
  const float after = c.update(p, 0.002f - 2e-6f, -1.0f);  // 2 nm back: motion
  CHECK(std::fabs(after - mid) < 1e-4f);

  // The sign model at the same reversal jumps by the full span.
  BacklashCompensator d;
  const BacklashParams ps = params(BacklashMode::kSign);
  d.update(ps, 0.0f, 1.0f);
  const float sign_before = d.update(ps, 0.1f, 1.0f);
  const float sign_after = d.update(ps, 0.1f - 1e-5f, -1.0f);  // 10 nm back: motion
  CHECK_NEAR(sign_before - sign_after, span, 1e-7f);
}

void test_landing_dust_is_no_reversal() {
  // The shaper may pass the target by one ulp and step back on its landing
  // ticks (+6e-8 mm then -6e-8 mm at -6e-5 mm/s, measured): no reversal.
  BacklashCompensator b;
  const BacklashParams p = params(BacklashMode::kSign);
  b.update(p, 0.80f, 1.0f);
  b.update(p, 0.8499999642f, 0.05f);
  b.update(p, 0.8500000238f, 6.79e-5f);
  CHECK_NEAR(b.update(p, 0.8499999642f, -5.96e-5f), 0.020f, 0.0f);
  CHECK_EQ(b.direction(), 1);
  CHECK_NEAR(b.update(p, 0.8499999642f, 0.0f), 0.020f, 0.0f);
  // A real reversal (a dt^2 / 2 = 25 nm back at 50 mm/s^2): taken at once.
  CHECK_NEAR(b.update(p, 0.8499999642f - 2.5e-5f, -0.05f), -0.030f, 0.0f);
  CHECK_EQ(b.direction(), -1);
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

void test_slew_at_rest_is_a_trapezoid_at_the_limits() {
  // A sign-model step of 0.6 mm (lambda+ + lambda- of a seed-like joint) at
  // rest, segment 2/3 limits: the applied offset moves at the speed limit at
  // most, changes speed by max_accel dt at most (the landing may brake one
  // extra a dt, shaping.h), is monotone, and lands exactly on the model's value.
  BacklashSlew slew;
  const float dt = 0.001f;
  const float vmax = 4.7f;
  const float accel = 50.0f;
  float previous = 0.0f;
  float previous_rate = 0.0f;
  int ticks = 0;
  bool monotone = true;
  bool speed_ok = true;
  bool accel_ok = true;
  while (slew.applied_mm() != 0.6f && ticks < 1000) {
    const float a = slew.update(0.6f, 0.0f, vmax, accel, dt);
    monotone = monotone && a >= previous && a <= 0.6f;
    speed_ok = speed_ok && a - previous <= vmax * dt * 1.0001f;
    accel_ok = accel_ok && std::fabs(slew.rate_mm_s() - previous_rate) <= 2.0f * accel * dt + 1e-4f;
    previous = a;
    previous_rate = slew.rate_mm_s();
    ++ticks;
  }
  CHECK(monotone);
  CHECK(speed_ok);
  CHECK(accel_ok);
  CHECK_NEAR(slew.applied_mm(), 0.6f, 0.0f);
  // Trapezoid: v/a + d/v = 94 + 128 ms (discrete: a few ticks more).
  CHECK(ticks >= 220 && ticks <= 226);
  slew.update(0.6f, 0.0f, vmax, accel, dt);
  CHECK_NEAR(slew.rate_mm_s(), 0.0f, 0.0f);  // arrived: no feedforward left
  // A reversal to -lambda-: the first tick moves a dt^2 the other way.
  const float a = slew.update(-0.3f, 0.0f, vmax, accel, dt);
  CHECK_NEAR(a, 0.6f - accel * dt * dt, 1e-6f);
  CHECK_NEAR(slew.rate_mm_s(), -accel * dt, 1e-4f);
}

void test_slew_shares_the_speed_limit_with_the_motion() {
  // The commanded motion's speed comes first: the offset gets what is left
  // under the limit, so |s_dot| + |rate| <= vmax while there is headroom
  // (a huge acceleration limit shows the speed bound in one tick)...
  const float dt = 0.001f;
  const float vmax = 9.4f;
  for (float s_dot : {0.0f, 2.0f, -5.0f, 8.0f}) {
    BacklashSlew slew;
    slew.update(1.0f, s_dot, vmax, 1e6f, dt);
    CHECK_NEAR(slew.rate_mm_s(), vmax - std::fabs(s_dot), 1e-3f);
    CHECK(std::fabs(s_dot) + slew.rate_mm_s() <= vmax * 1.0001f);
  }
  // ...and at least the floor in a cruise at (or above) the limit, so the
  // compensation completes even then; the nut asks for 1.1 x vmax at most,
  // under the 1.5 x overspeed trip.
  for (float s_dot : {9.4f, -9.4f, 12.0f}) {
    BacklashSlew slew;
    slew.update(-1.0f, s_dot, vmax, 1e6f, dt);
    CHECK_NEAR(slew.rate_mm_s(), -kBacklashSlewFloor * vmax, 1e-3f);
  }
  // reset() drops the applied offset (drives re-powered at the measurement).
  BacklashSlew slew;
  slew.update(1.0f, 0.0f, vmax, 100.0f, dt);
  slew.reset();
  CHECK_NEAR(slew.applied_mm(), 0.0f, 0.0f);
  CHECK_NEAR(slew.rate_mm_s(), 0.0f, 0.0f);
}

}  // namespace

int main() {
  test_sign_model();
  test_smooth_model_first_motion_is_eq864();
  test_smooth_model_reversal();
  test_mode_switch_at_run_time();
  test_landing_dust_is_no_reversal();
  test_slew_at_rest_is_a_trapezoid_at_the_limits();
  test_slew_shares_the_speed_limit_with_the_motion();
  return check::finish("test_core_backlash");
}
