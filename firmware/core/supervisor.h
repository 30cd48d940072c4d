// Safety supervision pieces the Unit composes: the fault latch (faults latch
// until CLEAR_FAULTS and are reported on change), the fault reaction table,
// the per-joint trip monitors and the deadline timers of the setpoint
// watchdog and the host heartbeat. Pure logic, no HAL: every input is a
// number handed in by the Unit, so each trip is testable on its own.
#pragma once

#include <cstdint>

namespace turbot::core {

// What a latched fault does to the drives (CiA 402's "fault reaction"):
//   kHold    decelerate at max_accel to a hold and keep holding with the PID
//            (the robot is inside a patient: backbones under elastic load
//            should stay where they are, not spring back);
//   kDisable gate drivers off now: the loop itself is suspect (a following
//            error, a stall, a position that cannot be trusted), so pushing on
//            would make it worse. The lead screws are not back-drivable: the
//            backbones stay put with the motors off.
enum class FaultReaction : uint8_t { kHold, kDisable };
FaultReaction fault_reaction(uint8_t code);

struct LatchedFault {
  uint8_t code = 0;
  uint8_t joint = 255;  // 255 = whole unit
  float value = 0.0f;   // the measurement that tripped it
};

class FaultLatch {
 public:
  static constexpr int kCapacity = 8;

  // Latch a fault. False when the same code is already latched for the same
  // joint (nothing new to report). Beyond kCapacity distinct faults the entry
  // is not stored but still counted.
  bool raise(uint8_t code, uint8_t joint, float value);
  void clear();

  bool active() const { return count_ > 0; }
  int count() const { return count_; }
  const LatchedFault& at(int i) const { return faults_[i]; }
  uint8_t first_code() const { return count_ > 0 ? faults_[0].code : 0; }
  bool has(uint8_t code) const;
  // Some latched fault demands the drives off.
  bool any_disable() const;
  // Faults raised since the last clear (saturating at 255), for the heartbeat.
  uint8_t raised_count() const { return raised_; }

 private:
  LatchedFault faults_[kCapacity];
  int count_ = 0;
  uint8_t raised_ = 0;
};

// Effort saturation longer than this is a stall, not a transient. A
// trapezoidal move saturates at most during its acceleration (max speed /
// max accel = 94 ms at the Table 4.1 speeds and the profile's 50-100 mm/s^2);
// the velocity feedforward keeps a top-speed cruise inside the limit (seg1
// needs ~91 % of 12 V at 4.7 mm/s, Table B.1 gives 4.9 mm/s at full voltage).
// A moving target that the joint cannot follow trips FOLLOWING_ERROR first
// (0.5 mm in ~0.1 s at top speed); what is left for this trip is a joint
// pushing at full effort against something while its target stands still: a
// jammed backbone, tissue, the hard stop. 300 ms is 3x the longest legitimate
// saturation and short against the motors' winding thermal time constants
// (seconds for 13 mm motors at stall current), and it caps how long the unit
// pushes at full force (150 N on segment 1) on whatever stopped it.
inline constexpr float kEffortLimitTripS = 0.300f;

// Overspeed: measured speed above this factor of the profile's Table 4.1
// speed for longer than kOverspeedLatencyS (the shaper never commands more
// than the profile speed; 1.5x is a runaway, not an overshoot).
inline constexpr float kOverspeedFactor = 1.5f;
inline constexpr float kOverspeedLatencyS = 0.010f;
// The homed nut position beyond the stroke end (the hard stop) for this long
// (the compensation's offset is inside the soft limit, Unit::target_limit_mm).
inline constexpr float kTravelLatencyS = 0.010f;

struct TripInputs {
  float following_error_mm = 0.0f;
  float following_error_trip_mm = 1.0f;
  float following_error_latency_s = 0.02f;
  bool effort_limited = false;
  bool check_travel = false;  // homed and under supervision
  float position_mm = 0.0f;
  float travel_limit_mm = 1.0f;
  float velocity_mm_s = 0.0f;
  float overspeed_mm_s = 1.0f;
};

// Per-joint trips: following error, effort limit, overspeed, travel.
class JointTrips {
 public:
  void reset();
  // One tick; returns 0 or the fault code that tripped (value = measurement).
  uint8_t update(const TripInputs& in, float dt_s, float* value);

  float effort_limited_s() const { return effort_s_; }
  float following_error_s() const { return following_s_; }

 private:
  float following_s_ = 0.0f;
  float effort_s_ = 0.0f;
  float overspeed_s_ = 0.0f;
  float travel_s_ = 0.0f;
};

// A deadline fed by events (a fresh setpoint group, a host heartbeat).
class Deadline {
 public:
  void arm(uint64_t now_us) {
    armed_ = true;
    fed_us_ = now_us;
  }
  void disarm() { armed_ = false; }
  void feed(uint64_t now_us) { fed_us_ = now_us; }
  bool armed() const { return armed_; }
  bool expired(uint64_t now_us, uint32_t timeout_us) const {
    return armed_ && now_us - fed_us_ > timeout_us;
  }
  uint64_t fed_us() const { return fed_us_; }

 private:
  bool armed_ = false;
  uint64_t fed_us_ = 0;
};

}  // namespace turbot::core
