// Sensor unit conversions shared by the core and the SIL plant, so both sides
// read an encoder count or a pot conversion the same way (a plant that used a
// different scale than the firmware would hide exactly the bugs SIL is for).
//
// Joint coordinates are millimetres of backbone (or insertion stage) travel,
// centred: 0 mm = mid-stroke = the straight robot (Eq. 4.1 with theta = pi/2).
#pragma once

#include <cstdint>

#include "turbot_profile.h"

namespace turbot::core {

// Linear travel per quadrature count of the MOTOR shaft encoder:
// lead_mm_per_rev / (gear_ratio * encoder_counts_per_motor_rev) (Table B.1/B.2).
// seg1: 0.60911 / (16.5765 * 1024) = 35.9 nm; seg2/3: 27.6 nm; insertion 0.25 um.
constexpr float encoder_mm_per_count(int joint) {
  return profile::kJoint[joint].lead_mm_per_rev /
         (profile::kJoint[joint].gear_ratio * profile::kJoint[joint].encoder_counts_per_motor_rev);
}

// Counts since power-up -> mm of nut travel, WITHOUT the homing offset.
// Exact in float up to 2^24 counts (> 600 mm on any joint).
constexpr float encoder_counts_to_mm(int joint, int32_t count) {
  return static_cast<float>(count) * encoder_mm_per_count(joint);
}

// Largest raw ADC value of a pot channel: 2^bits - 1 (4095 for 12 bits).
constexpr uint16_t pot_full_scale_raw(int joint) {
  return static_cast<uint16_t>((1u << static_cast<unsigned>(profile::kJoint[joint].pot_adc_bits)) -
                               1u);
}

// One ADC step in mm (12 mm / 4095 = 2.93 um for the backbone joints).
constexpr float pot_mm_per_lsb(int joint) {
  return profile::kJoint[joint].pot_range_mm / static_cast<float>(pot_full_scale_raw(joint));
}

// Raw pot conversion -> mm, centred: raw / (2^bits - 1) * range - range / 2.
constexpr float pot_raw_to_mm(int joint, uint16_t raw) {
  return static_cast<float>(raw) * pot_mm_per_lsb(joint) -
         0.5f * profile::kJoint[joint].pot_range_mm;
}

// Exact inverse of pot_raw_to_mm before quantisation (the plant rounds and
// clips it to [0, full scale]; the core uses it for plausibility bounds).
constexpr float pot_mm_to_raw_unquantised(int joint, float mm) {
  return (mm + 0.5f * profile::kJoint[joint].pot_range_mm) / pot_mm_per_lsb(joint);
}

}  // namespace turbot::core
