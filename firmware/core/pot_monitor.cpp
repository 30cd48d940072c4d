#include "core/pot_monitor.h"

#include <cmath>

#include "core/codes.h"

namespace turbot::core {

PotEncoderMonitor::PotEncoderMonitor()
    : latency_s_(static_cast<float>(profile::kHomingPotEncoderTripLatencyMs) * 1e-3f) {
  for (int j = 0; j < profile::kJointCount; ++j)
    trip_mm_[j] = profile::kJoint[j].pot_encoder_trip_mm;
}

PotEncoderMonitor::PotEncoderMonitor(float trip_mm, float latency_s) : latency_s_(latency_s) {
  for (float& t : trip_mm_) t = trip_mm;
}

float PotEncoderMonitor::trip_mm(int joint) const {
  return (joint < 0 || joint >= profile::kJointCount) ? 0.0f : trip_mm_[joint];
}

uint8_t PotEncoderMonitor::tick(int joint, float pot_mm, float encoder_mm, float dt_s) {
  if (joint < 0 || joint >= profile::kJointCount) return code::kBadJoint;
  const float err = pot_mm - encoder_mm;
  error_mm_[joint] = err;
  // !(|err| <= trip) so that NaN counts as over the distance.
  const bool over = !(std::fabs(err) <= trip_mm_[joint]);
  over_[joint] = over;
  if (!over) {
    over_s_[joint] = 0.0f;
    tripped_[joint] = false;
    return code::kOk;
  }
  if (dt_s > 0.0f) over_s_[joint] += dt_s;
  // "Longer than the latency": a disagreement of exactly the latency passes.
  tripped_[joint] = over_s_[joint] > latency_s_ * (1.0f + 1e-4f);
  return tripped_[joint] ? code::kPotEncoderMismatch : code::kOk;
}

void PotEncoderMonitor::reset() {
  for (int j = 0; j < profile::kJointCount; ++j) reset(j);
}

void PotEncoderMonitor::reset(int joint) {
  if (joint < 0 || joint >= profile::kJointCount) return;
  error_mm_[joint] = 0.0f;
  over_s_[joint] = 0.0f;
  over_[joint] = false;
  tripped_[joint] = false;
}

float PotEncoderMonitor::error_mm(int joint) const {
  return (joint < 0 || joint >= profile::kJointCount) ? 0.0f : error_mm_[joint];
}

bool PotEncoderMonitor::ok(int joint) const {
  return joint >= 0 && joint < profile::kJointCount && !over_[joint];
}

bool PotEncoderMonitor::tripped(int joint) const {
  return joint >= 0 && joint < profile::kJointCount && tripped_[joint];
}

}  // namespace turbot::core
