// The motion guard: the one place where the unit's motion rules are judged,
// for every source of motion (configuration groups, joint jogs, homing moves,
// stops, parameter changes) before the shaper and the PID act on it, and again
// on the shaped trajectory every tick. Pure functions on joint-space snapshots
// plus a little per-tick state; the Unit feeds it (firmware/core/README.md,
// "Motion invariants", lists the rules and the tests that prove them).
//
// Sheath rule (seed 5.2.3.1, Fig. 5.7): the base of segment s (1..3) is inside
// the sheath when q_ins < -(l_1 + ... + l_{s-1}) (sheath_depth_mm). A segment
// whose base is, or may come to be, inside the sheath must be straight.
//
// "Straight" is judged in joint space, from the backbone positions (shaped
// setpoints, before the backlash offset: what the compensation makes the
// backbones follow). Per segment the joint map is linear in
// (X, Y) = kappa (theta - pi/2)(cos delta, sin delta) (joint_map.h, Eq. 4.1 /
// 5.10): q_j = X cos(phi_j) - Y sin(phi_j), phi_j = (j-1) 2pi/3, so
//   X = 2/3 (q_1 - q_2/2 - q_3/2),  Y = (q_3 - q_2) / sqrt(3),
// and the bend amplitude u = sqrt(X^2 + Y^2) = kappa |theta - pi/2| (mm of
// differential backbone displacement; common mode, a length change, is no
// bend). Segment 3 is judged on q_3j - q_2j (its actuators carry segment 2's
// motion). A segment is straight when u <= kStraightBendMm = 0.005 mm: by
// Eq. 4.1 with kappa = r = 1.725 mm that is 0.17 deg of bend (less with the
// calibrated kappa >= r), four times the 0.0013 mm joint resolution of
// Eq. 4.7. Judging in mm, not theta, keeps a kappa parameter out of the rule.
//
// Where a joint may be: its shaped position, its stopping point at the
// profile's stop deceleration (where a STOP now would leave it), and the
// target its source drives it to (jog target, stream group, hold point). The
// stage's low point is the lowest of the three; a segment's bend is the largest
// over the three.
#pragma once

#include <cstdint>

#include "hal/hal.h"
#include "turbot_profile.h"

namespace turbot::core {

// Joint-space snapshot of the ten joints (mm; backbones uncompensated).
struct GuardSnapshot {
  float position_mm[hal::kJointCount] = {};  // shaped setpoint now
  float stop_mm[hal::kJointCount] = {};      // stopping point at the stop deceleration
  float target_mm[hal::kJointCount] = {};    // where the joint's source drives it
};

namespace guard_detail {
// 1 / (2 a_stop) per joint, folded at compile time.
struct HalfInvDecel {
  float v[hal::kJointCount];
  constexpr HalfInvDecel() : v() {
    for (int j = 0; j < hal::kJointCount; ++j) v[j] = 0.5f / profile::kJoint[j].stop_decel_mm_s2;
  }
};
inline constexpr HalfInvDecel kHalfInvDecel{};
}  // namespace guard_detail

class MotionGuard {
 public:
  static constexpr int kJoints = hal::kJointCount;
  static constexpr int kStage = 9;
  // Straight within this bend amplitude (see above).
  static constexpr float kStraightBendMm = 0.005f;
  // Insertion tolerance of the sheath boundary: 0.1 um (400 stage encoder
  // counts' worth of float rounding at 60 mm is 4 nm; the wire LSB is 10 nm),
  // so a stage braking exactly onto a boundary is not judged inside it.
  static constexpr float kSheathBandMm = 1e-4f;
  // Comparison slack for "does not increase" (float rounding of positions).
  static constexpr float kSlackMm = 1e-6f;

  // Depth of segment s's base (0-based s): inside when q_ins < -depth.
  static float sheath_depth_mm(int s);
  // The profile's stop deceleration of joint j (a floor no parameter lowers).
  static float stop_decel_mm_s2(int j) { return profile::kJoint[j].stop_decel_mm_s2; }
  // Where joint j comes to rest braking at its stop deceleration from
  // (position, velocity), in the shaper's exact discrete form (inline: ten a
  // tick).
  static float stopping_point_mm(int j, float position_mm, float velocity_mm_s, float dt_s) {
    const float a = stop_decel_mm_s2(j);
    const float v = velocity_mm_s >= 0.0f ? velocity_mm_s : -velocity_mm_s;
    const float distance = v * (v + a * dt_s) * guard_detail::kHalfInvDecel.v[j];
    return position_mm + (velocity_mm_s >= 0.0f ? distance : -distance);
  }
  // Bend amplitude u (mm) of segment s (0-based) from ten joint positions.
  static float bend_mm(int s, const float (&q)[kJoints]);
  // The joints whose positions a segment's bend depends on, as a mask.
  static uint16_t segment_joints_mask(int s);
  // Is the bend of segment s known (its joints homed) and the stage homed?
  static bool judged(int s, uint16_t homed_mask);

  // Acceptance of new targets (a group: all ten; a jog: one changed). Returns
  // 0 to accept, or the segment (1..3) the command would leave bent inside the
  // sheath. A command is accepted when afterwards no judged segment is both
  // bent (max of position, stop, new target) and sheathed (stage low point of
  // position, stop, new target); or when it only reduces such a violation: it
  // does not increase the segment's target bend (beyond max(tolerance, the
  // old target bend)) and does not lower the stage's target.
  static int check_targets(const GuardSnapshot& now, const float (&new_target_mm)[kJoints],
                           uint16_t homed_mask);

  // Lowest position the stage's shaper may take this tick: the sheath boundary
  // of the most distal segment that is bent anywhere in the snapshot (so the
  // stage cannot enter before the bend is gone), -1e30 when none. *segment is
  // that segment (1..3) or 0.
  static float stage_wall_mm(const GuardSnapshot& now, uint16_t homed_mask, int* segment);

  // After shaping: the segment (1..3) whose bend grew this tick beyond the
  // tolerance while the stage (position or stopping point) is inside its
  // boundary, or 0. The acceptance rules keep this at 0; it is the backstop.
  static int check_tick(const float (&before_mm)[kJoints], const float (&after_mm)[kJoints],
                        float stage_stop_mm, uint16_t homed_mask);

  // Parameters the drives depend on to stop and to trip (timeouts,
  // accelerations, following-error and effort trips, PID gains): never
  // changed while the drives are on.
  static bool is_safety_param(int index);
  // Backlash-compensation parameters (they move the nut: the offset).
  static bool is_backlash_param(int index);
  // Does b differ from a in any parameter for which pred(index) holds?
  static bool differs(const float* a, const float* b, bool (*pred)(int));

  // ---- Events of the per-tick guard (backstops: reported and counted). ----
  struct Stats {
    uint32_t refusals = 0;          // commands refused with SHEATH_INTERLOCK
    uint32_t stage_wall_ticks = 0;  // ticks the sheath wall bound the stage
    uint32_t bend_trips = 0;        // check_tick found a sheathed bend growing
    uint32_t nut_clamps = 0;        // ticks a nut command was held at its soft limit
  };
  Stats stats;
  bool stage_wall_active = false;  // previous tick (edge for the report)
  bool bend_trip_active = false;
};

}  // namespace turbot::core
