// Setpoint shaping (trapezoidal jog, stream tracking with speed/accel limits,
// controlled stop) and the stream interpolator (linear, no extrapolation).
#include <cmath>

#include "check.h"
#include "core/interpolator.h"
#include "core/shaping.h"

using turbot::core::SetpointShaper;
using turbot::core::ShapingLimits;
using turbot::core::StreamInterpolator;

namespace {

constexpr float kDt = 1e-3f;

void test_trapezoid() {
  // 2 mm jog at 4.7 mm/s, 50 mm/s^2 (seg1 profile): accelerate 94 ms, cruise,
  // decelerate, land exactly, never exceed either limit, never reverse.
  SetpointShaper s;
  s.reset(0.0f);
  const ShapingLimits lim{4.7f, 50.0f};
  float v_prev = 0.0f;
  float v_peak = 0.0f;
  float a_peak = 0.0f;
  bool reversed = false;
  bool cruise_limited = false;
  int reached_at = -1;
  int over_accel_ticks = 0;
  float x_prev = 0.0f;
  for (int k = 0; k < 2000 && reached_at < 0; ++k) {
    s.update(2.0f, 0.0f, lim, kDt);
    v_peak = std::fmax(v_peak, std::fabs(s.velocity_mm_s()));
    const float a_now = std::fabs(s.velocity_mm_s() - v_prev) / kDt;
    a_peak = std::fmax(a_peak, a_now);
    if (a_now > 50.0f * 1.001f) ++over_accel_ticks;
    reversed = reversed || s.position_mm() < x_prev - 1e-7f;
    cruise_limited = cruise_limited || s.speed_limited();
    v_prev = s.velocity_mm_s();
    x_prev = s.position_mm();
    if (s.target_reached()) reached_at = k;
  }
  // Ideal time: d / v + v / a = 0.4255 + 0.094 = 0.520 s.
  std::printf("trapezoid 2 mm: reached at %d ms (ideal 520), v peak %.4f, a peak %.2f\n",
              reached_at, static_cast<double>(v_peak), static_cast<double>(a_peak));
  CHECK(reached_at > 515 && reached_at < 530);
  CHECK(v_peak <= 4.7f + 1e-4f);
  CHECK(v_peak >= 4.7f - 1e-4f);  // it did cruise
  // Only the exact landing step may brake harder, and by less than a dt more
  // (it absorbs float rounding of the position instead of overshooting).
  CHECK(over_accel_ticks <= 1);
  CHECK(a_peak <= 2.0f * 50.0f);
  CHECK(!reversed);
  CHECK(cruise_limited);
  CHECK_EQ(s.position_mm() == 2.0f, true);  // lands bit-exactly
  CHECK_NEAR(s.velocity_mm_s(), 0.0f, 0.0f);

  // A short move (triangle: never reaches the speed limit).
  s.reset(1.0f);
  int k = 0;
  for (; k < 1000; ++k) {
    s.update(1.01f, 0.0f, lim, kDt);
    CHECK(!s.speed_limited());
    if (s.target_reached()) break;
  }
  // Triangle time 2 sqrt(d / a) = 28.3 ms.
  CHECK(k >= 28 && k <= 32);
  CHECK_EQ(s.position_mm() == 1.01f, true);
}

void test_tracking_and_limits() {
  SetpointShaper s;
  s.reset(0.0f);
  const ShapingLimits lim{4.7f, 50.0f};
  // A ramp at 2 mm/s (within limits) is followed with zero lag once caught.
  float target = 0.0f;
  for (int k = 0; k < 500; ++k) {
    target += 2.0f * kDt;
    s.update(target, 2.0f, lim, kDt);
  }
  CHECK_NEAR(s.position_mm(), target + 2.0f * kDt, 1e-5f);
  CHECK_NEAR(s.velocity_mm_s(), 2.0f, 1e-4f);
  CHECK(!s.speed_limited());
  // A ramp at 10 mm/s: speed limited to 4.7 and reported every tick.
  s.reset(0.0f);
  target = 0.0f;
  int limited_ticks = 0;
  for (int k = 0; k < 500; ++k) {
    target += 10.0f * kDt;
    s.update(target, 10.0f, lim, kDt);
    if (s.speed_limited()) ++limited_ticks;
    CHECK(s.velocity_mm_s() <= 4.7f + 1e-5f);
  }
  CHECK(limited_ticks > 400);
}

void test_stop() {
  // Controlled stop from cruise: hold point never short, no reversal.
  SetpointShaper s;
  s.reset(0.0f);
  const ShapingLimits lim{4.7f, 50.0f};
  for (int k = 0; k < 300; ++k) s.update(10.0f, 0.0f, lim, kDt);
  CHECK_NEAR(s.velocity_mm_s(), 4.7f, 1e-4f);
  const float hold = s.stopping_point_mm(lim.max_accel_mm_s2, kDt);
  // v^2 / 2a = 0.2209 mm (+ one tick of margin).
  CHECK(hold - s.position_mm() >= 0.2209f);
  CHECK(hold - s.position_mm() <= 0.2209f + 4.7f * kDt + 1e-4f);
  float x_prev = s.position_mm();
  int k = 0;
  for (; k < 1000; ++k) {
    s.update(hold, 0.0f, lim, kDt);
    CHECK(s.position_mm() >= x_prev - 1e-7f);
    x_prev = s.position_mm();
    if (s.target_reached()) break;
  }
  CHECK(k <= 100);  // 4.7 / 50 = 94 ms
  CHECK_EQ(s.position_mm() == hold, true);
}

void test_interpolator() {
  StreamInterpolator it;
  float q0[10] = {};
  it.reset(q0);
  float q1[10] = {};
  for (int j = 0; j < 10; ++j) q1[j] = 0.004f * static_cast<float>(j + 1);
  it.commit(q1, 0.004f);  // 250 Hz
  // Linear over one period: 1/4, 2/4, 3/4, 1 of the step; then hold.
  for (int k = 1; k <= 4; ++k) {
    it.advance(kDt);
    CHECK_NEAR(it.position_mm(9), q1[9] * static_cast<float>(k) / 4.0f, 1e-7f);
    if (k < 4) CHECK_NEAR(it.velocity_mm_s(9), q1[9] / 0.004f, 1e-3f);
  }
  for (int k = 0; k < 10; ++k) {
    it.advance(kDt);
    CHECK_NEAR(it.position_mm(9), q1[9], 0.0f);  // never extrapolated
    CHECK_NEAR(it.velocity_mm_s(9), 0.0f, 0.0f);
  }
  CHECK(it.holding());
  // A group that arrives mid-segment starts from the current output (no jump).
  float q2[10] = {};
  it.commit(q2, 0.004f);
  it.advance(kDt);
  it.advance(kDt);
  const float mid = it.position_mm(9);
  CHECK_NEAR(mid, 0.5f * q1[9], 1e-7f);
  it.commit(q1, 0.004f);
  it.advance(kDt);
  CHECK(std::fabs(it.position_mm(9) - mid) <= 0.02f / 4.0f + 1e-6f);
}

// A stream running at full speed into the soft limit and stopping dead there
// (or asking beyond it) must not carry the shaper past the wall: it brakes in
// time, lands on the wall exactly, reports it, and can leave it inward.
void test_travel_walls() {
  ShapingLimits lim{4.7f, 50.0f};
  lim.min_mm = -2.3f;
  lim.max_mm = 2.3f;
  SetpointShaper sh;
  sh.reset(0.0f);
  float target = 0.0f;
  float peak = 0.0f;
  bool braked_early = false;
  for (int k = 0; k < 3000; ++k) {
    const bool moving = target < 2.3f;
    target = moving ? std::fmin(target + 4.6f * kDt, 2.3f) : 2.3f;
    // The stream's velocity stays at 4.6 mm/s up to the limit, then 0.
    sh.update(moving ? target : 2.6f, moving ? 4.6f : 0.0f, lim, kDt);
    peak = std::fmax(peak, sh.position_mm());
    if (sh.wall_limited() && sh.position_mm() < 2.2f) braked_early = true;
  }
  CHECK(peak <= 2.3f);
  CHECK_NEAR(sh.position_mm(), 2.3f, 1e-6f);
  CHECK_NEAR(sh.velocity_mm_s(), 0.0f, 1e-6f);
  CHECK(braked_early);  // v^2 / 2a = 0.21 mm before the wall
  CHECK(sh.wall_limited());
  // Without walls the same stream overshoots by about v^2 / 2a.
  SetpointShaper free_sh;
  free_sh.reset(0.0f);
  const ShapingLimits no_walls{4.7f, 50.0f};
  float free_peak = 0.0f;
  target = 0.0f;
  for (int k = 0; k < 3000; ++k) {
    const bool moving = target < 2.3f;
    target = moving ? std::fmin(target + 4.6f * kDt, 2.3f) : 2.3f;
    free_sh.update(target, moving ? 4.6f : 0.0f, no_walls, kDt);
    free_peak = std::fmax(free_peak, free_sh.position_mm());
  }
  std::printf("stream stopping dead at 2.3 mm from 4.6 mm/s: peak %.4f mm free, %.4f walled\n",
              static_cast<double>(free_peak), static_cast<double>(peak));
  CHECK(free_peak > 2.3f + 0.02f);
  // Inward motion from the wall is free; the lower wall holds the same way.
  for (int k = 0; k < 3000; ++k) sh.update(-5.0f, 0.0f, lim, kDt);
  CHECK_NEAR(sh.position_mm(), -2.3f, 1e-6f);
  CHECK(sh.position_mm() >= -2.3f);
}

}  // namespace

int main() {
  test_travel_walls();
  test_trapezoid();
  test_tracking_and_limits();
  test_stop();
  test_interpolator();
  return check::finish("test_core_shaping");
}
