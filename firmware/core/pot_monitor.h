// Continuous pot/encoder consistency check after homing (dVRK style): the
// homed encoder and the pot measure the same joint through different paths
// (motor shaft vs carriage), so a slipping coupling, a lost encoder count, a
// pot that went open or stuck, or a wrong offset shows as their disagreement.
// |pot - encoder| above the joint's profile pot_encoder_trip_mm for longer
// than homing.pot_encoder_trip_latency_ms trips POT_ENCODER_MISMATCH. The
// latency ignores single-sample spikes; the distance sits above the honest
// differences (backbone pots: noise 4.5 um rms, linearity <= 12 um; pot and
// encoder both read the nut, the bridge's play is downstream -> 0.1 mm; the
// 130 mm insertion pot has
// 130 um of linearity error alone -> 0.5 mm) and below what a homing error of
// consequence would be.
#pragma once

#include <cstdint>

#include "turbot_profile.h"

namespace turbot::core {

class PotEncoderMonitor {
 public:
  PotEncoderMonitor();  // per-joint distances and the latency from the profile
  PotEncoderMonitor(float trip_mm, float latency_s);  // one distance for every joint

  // One sample of joint `joint`: returns 0 while consistent (or not yet past
  // the latency), POT_ENCODER_MISMATCH from the first tick the disagreement has
  // lasted longer than the latency and for as long as it lasts. A non-finite
  // input counts as disagreement (fail safe). Joint out of range -> BAD_JOINT.
  uint8_t tick(int joint, float pot_mm, float encoder_mm, float dt_s);

  void reset();  // all joints (after homing, after CLEAR_FAULTS)
  void reset(int joint);
  float error_mm(int joint) const;  // last pot - encoder
  bool ok(int joint) const;         // not over the distance right now (JOINT_STATUS)
  bool tripped(int joint) const;    // over the distance for longer than the latency
  float trip_mm(int joint) const;
  float latency_s() const { return latency_s_; }

 private:
  float trip_mm_[profile::kJointCount] = {};
  float latency_s_;
  float error_mm_[profile::kJointCount] = {};
  float over_s_[profile::kJointCount] = {};
  bool over_[profile::kJointCount] = {};
  bool tripped_[profile::kJointCount] = {};
};

}  // namespace turbot::core
