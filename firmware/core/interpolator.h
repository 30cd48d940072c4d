// Interpolation of the host's configuration stream (125-500 Hz) to the 1 kHz
// tick. Each committed group becomes a straight segment from where the output
// is now to the group's joint targets, covered in one stream period; after
// that period the output holds the last group. So the output is continuous
// (a group that arrives early or late never makes it jump), it is linear
// between the last two groups, and it never extrapolates beyond one period:
// a late or lost group means a hold, not a guess. The cost is one period of
// latency (4 ms at 250 Hz), the usual price of interpolating instead of
// extrapolating.
#pragma once

#include "hal/hal.h"

namespace turbot::core {

class StreamInterpolator {
 public:
  static constexpr int kJoints = hal::kJointCount;

  // Hold at q_mm.
  void reset(const float (&q_mm)[kJoints]);
  // Start a new segment from the current output to q_mm over period_s.
  void commit(const float (&q_mm)[kJoints], float period_s);
  // Advance by one tick; position()/velocity() then give the new sample.
  void advance(float dt_s);

  float position_mm(int joint) const { return position_mm_[joint]; }
  float velocity_mm_s(int joint) const { return velocity_mm_s_[joint]; }
  const float (&end_mm() const)[kJoints] { return end_mm_; }
  // The last group's targets are reached and held.
  bool holding() const { return elapsed_s_ >= period_s_; }

 private:
  float start_mm_[kJoints] = {};
  float end_mm_[kJoints] = {};
  float position_mm_[kJoints] = {};
  float velocity_mm_s_[kJoints] = {};
  float period_s_ = 0.0f;
  float elapsed_s_ = 0.0f;
};

}  // namespace turbot::core
