// Backlash compensation of one joint: an offset added to the commanded joint
// target (feedforward) so that the backbone, not the nut, ends where it was
// commanded. Driven by the commanded (shaped) joint position s and velocity
// s_dot, never by the measurement, so it cannot chatter on encoder noise.
//
// Mode 1, sign model (seed Eq. 5.10): offset = lambda+ while moving forward,
// -lambda- while moving backward. sgn(0) is read as "the last direction of
// motion": at rest the slack stays taken up on the side it was taken up (a
// literal sgn(0) = 0 would drop the target by lambda at every stop).
//
// Mode 2, smooth model (seed Eq. 8.64). As printed,
//   lambda = lambda+ + e^{-a1 (s - s_c)} - (1 + lambda+) e^{-a2 (s - s_c)}   s_dot >= 0
//   lambda = -lambda- - e^{-a3 (s - s_c)} + (1 + lambda-) e^{-a4 (s - s_c)}  s_dot < 0
// with s_c ("s check") the position at the last reversal. Our reading:
//  - the distance since the reversal is d = |s - s_c| on both branches (after a
//    reversal to s_dot < 0, s - s_c is negative and the printed exponents would
//    grow without bound);
//  - the branch is the last direction of motion (s_dot = 0 keeps the branch,
//    as in mode 1), a reversal being a change of that direction;
//  - the printed equation starts every transition at 0, which is a jump of
//    lambda+ (or lambda-) at the reversal. We start it at lambda_c, the offset
//    at the reversal, and let it travel the span L = lambda+ - lambda_c (or
//    lambda_c + lambda-) with the printed shape:
//      lambda = lambda_c + [L + e^{-a1 d} - (1 + L) e^{-a2 d}]         forward
//      lambda = lambda_c - [L + e^{-a3 d} - (1 + L) e^{-a4 d}]         backward
//    For lambda_c = 0 this is Eq. 8.64 exactly; it is continuous at every
//    reversal and tends to +lambda+ / -lambda-. With a1 = a2 (and a3 = a4) it is
//    the clean exponential lambda_c + L (1 - e^{-a d}); the constant 1 of the
//    printed equation is taken in mm, so a1 != a2 adds a transient of order
//    1 mm: identify those pairs with care (defaults are equal, 300 /mm, which the
//    seed notes is close to the sign model).
// Mode 0 is off. The mode may change at run time; the direction and reversal
// point are tracked in every mode so a switch starts from the true state.
#pragma once

#include <cstdint>

#include "core/shaping.h"

namespace turbot::core {

enum class BacklashMode : uint8_t { kOff = 0, kSign = 1, kSmooth = 2 };

struct BacklashParams {
  BacklashMode mode = BacklashMode::kOff;
  float lambda_pos_mm = 0.0f;
  float lambda_neg_mm = 0.0f;
  float a1_per_mm = 300.0f;
  float a2_per_mm = 300.0f;
  float a3_per_mm = 300.0f;
  float a4_per_mm = 300.0f;
};

class BacklashCompensator {
 public:
  // Forget the direction history (after homing, an e-stop, a reset).
  void reset();
  // The play known to be taken up forward at s_mm with offset_mm in force
  // (homing ends so): direction +1, every transition term decayed, so a
  // forward motion keeps the offset and the first backward one is a reversal.
  void preset_forward(float s_mm, float offset_mm);
  // One tick: returns the offset to add to the commanded position s_mm.
  float update(const BacklashParams& p, float s_mm, float s_dot_mm_s);

  float offset_mm() const { return offset_mm_; }
  int8_t direction() const { return direction_; }  // -1, 0 (none yet), +1
  // s_check: the commanded position where the last reversal happened (the
  // last sample of the old direction).
  float reversal_mm() const { return reversal_mm_; }

 private:
  int8_t direction_ = 0;
  float reversal_mm_ = 0.0f;
  float offset_at_reversal_mm_ = 0.0f;
  float previous_s_mm_ = 0.0f;
  bool primed_ = false;
  float offset_mm_ = 0.0f;
};

// The offset as it reaches the command: the model's offset (above) changes by
// up to lambda+ + lambda- at a reversal (a step with the sign model, ~1/a mm
// of travel with the smooth one), and a step in the commanded nut position is
// a velocity the drive cannot make: OVERSPEED (1.5 x max speed) or
// FOLLOWING_ERROR trips, or at best a PID kick. So the applied offset follows
// the model's through a second-order limiter (the joint's SetpointShaper
// logic: trapezoid, lands exactly, never overshoots a fixed target, so the
// nut makes no reversal of its own at the end of a take-up) with
//  - speed max(max_speed - |s_dot|, kBacklashSlewFloor x max_speed): what the
//    shaped motion leaves unused under the joint's speed limit. At a reversal
//    s_dot passes through zero, so the offset gets (nearly) the whole speed
//    limit just when it is needed, and the nut's commanded speed |s_dot| +
//    rate stays at the limit, which every drive makes (free speeds 5.2 / 9.8 /
//    9.8 mm/s vs 4.7 / 4.7 / 9.4): no saturation, no trip. The floor keeps the
//    offset moving in a cruise at full speed (the nut then asks for at most
//    1.1 x the limit, under the 1.5 x OVERSPEED trip);
//  - the joint's acceleration limit: a velocity step of the command would
//    make the PI loop overshoot in speed and in position at both ends of the
//    take-up (measured: 1.3 x vmax and ~20 um on segment 2).
// A take-up from rest of 0.66 mm (segment 2) then lasts ~0.22 s, 0.80 mm on
// segment 3 ~0.18 s; the backbone lags its target by the part of lambda not
// yet applied, never more.
inline constexpr float kBacklashSlewFloor = 0.1f;

class BacklashSlew {
 public:
  void reset() { shaper_.reset(0.0f); }
  // At rest with applied_mm in force (see BacklashCompensator::preset_forward).
  void preset(float applied_mm) { shaper_.reset(applied_mm); }
  // One tick toward target_mm (the model's offset); returns the applied offset.
  float update(float target_mm, float s_dot_mm_s, float max_speed_mm_s, float max_accel_mm_s2,
               float dt_s);
  float applied_mm() const { return shaper_.position_mm(); }
  float rate_mm_s() const { return shaper_.velocity_mm_s(); }

 private:
  SetpointShaper shaper_;
};

}  // namespace turbot::core
