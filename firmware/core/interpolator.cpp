#include "core/interpolator.h"

namespace turbot::core {

void StreamInterpolator::reset(const float (&q_mm)[kJoints]) {
  for (int j = 0; j < kJoints; ++j) {
    start_mm_[j] = q_mm[j];
    end_mm_[j] = q_mm[j];
    position_mm_[j] = q_mm[j];
    velocity_mm_s_[j] = 0.0f;
  }
  period_s_ = 0.0f;
  elapsed_s_ = 0.0f;
}

void StreamInterpolator::commit(const float (&q_mm)[kJoints], float period_s) {
  for (int j = 0; j < kJoints; ++j) {
    start_mm_[j] = position_mm_[j];
    end_mm_[j] = q_mm[j];
  }
  period_s_ = period_s > 0.0f ? period_s : 0.0f;
  elapsed_s_ = 0.0f;
}

void StreamInterpolator::advance(float dt_s) {
  elapsed_s_ += dt_s;
  if (period_s_ <= 0.0f || elapsed_s_ >= period_s_) {
    // Past one period: hold exactly the last group.
    elapsed_s_ = period_s_;
    for (int j = 0; j < kJoints; ++j) {
      position_mm_[j] = end_mm_[j];
      velocity_mm_s_[j] = 0.0f;
    }
    return;
  }
  const float s = elapsed_s_ / period_s_;
  const float inv_period = 1.0f / period_s_;
  for (int j = 0; j < kJoints; ++j) {
    const float span = end_mm_[j] - start_mm_[j];
    position_mm_[j] = start_mm_[j] + span * s;
    velocity_mm_s_[j] = span * inv_period;
  }
}

}  // namespace turbot::core
