// Setpoint shaping for one joint: a discrete-time, time-optimal second-order
// limiter. It follows a target position that may itself move at a target
// velocity (the interpolated configuration stream) while never exceeding the
// joint's speed limit nor changing velocity by more than max_accel * dt per
// tick. For a fixed target (a jog, a homing move, a stop) the result is the
// trapezoidal profile: accelerate at max_accel, cruise at the speed limit,
// decelerate at max_accel, land exactly on the target.
//
// The braking velocity is the exact discrete one: from velocity n * a * dt the
// limiter covers a dt^2 n (n + 1) / 2 before it stops, so it brakes at
//   v_stop(e) = (-a dt + sqrt(a^2 dt^2 + 8 a |e|)) / 2
// and never overshoots a fixed target (no reversal, which would wake the
// backlash). The last step is taken exactly (e <= a dt^2), so the target is
// reached bit-exactly and target_reached() is a clean boolean. That landing
// step may brake by up to one extra a dt (a velocity change below 2 a dt, once)
// when float rounding of the position left the curve a hair fast: nanometres
// of overshoot and a reversal would be worse than that.
#pragma once

namespace turbot::core {

struct ShapingLimits {
  float max_speed_mm_s = 1.0f;
  float max_accel_mm_s2 = 1.0f;
  // Travel walls (the soft limits of a homed joint). The shaper brakes for
  // them as for a fixed target, so its output never passes a wall whatever
  // the stream does: a stream that stops dead at the limit at full speed
  // would otherwise carry the joint v^2 / 2a beyond it.
  float min_mm = -1e30f;
  float max_mm = 1e30f;
};

class SetpointShaper {
 public:
  // At rest at position_mm.
  void reset(float position_mm);

  // Advance one tick towards target_mm, which moves at target_velocity_mm_s.
  void update(float target_mm, float target_velocity_mm_s, const ShapingLimits& limits, float dt_s);

  // Where the shaper would come to rest braking at max_accel from now on
  // (the hold point of a controlled stop). Never short of the true stop, so a
  // stop never needs a reversal.
  float stopping_point_mm(float max_accel_mm_s2, float dt_s) const;

  // Re-express the state in coordinates offset by delta_mm (a homing offset
  // was set): same motion, new numbers.
  void shift(float delta_mm) { position_mm_ += delta_mm; }

  float position_mm() const { return position_mm_; }
  float velocity_mm_s() const { return velocity_mm_s_; }
  // The speed limit bound this tick (the target asked for more).
  bool speed_limited() const { return speed_limited_; }
  // A travel wall bound this tick (braking for it, or resting on it).
  bool wall_limited() const { return wall_limited_; }
  // On the target and moving with it (at rest for a fixed target).
  bool target_reached() const { return target_reached_; }

 private:
  float position_mm_ = 0.0f;
  float velocity_mm_s_ = 0.0f;
  bool speed_limited_ = false;
  bool wall_limited_ = false;
  bool target_reached_ = true;
};

}  // namespace turbot::core
