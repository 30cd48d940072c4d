// The motion guard's rules as pure functions (motion_guard.h): the bend read
// from joint positions, acceptance of new targets (sheath rule, the way out),
// the stage's sheath wall, the per-tick backstop, the stop deceleration and
// which parameters are safety parameters.
#include <cmath>

#include "check.h"
#include "core/joint_map.h"
#include "core/motion_guard.h"
#include "core/shaping.h"
#include "turbot_params.h"
#include "turbot_profile.h"

using turbot::core::Configuration;
using turbot::core::GuardSnapshot;
using turbot::core::JointMap;
using turbot::core::JointVector;
using turbot::core::MotionGuard;
namespace params = turbot::params;
namespace prof = turbot::profile;

namespace {

constexpr float kHalfPi = turbot::core::kStraightThetaRad;
constexpr float kDeg = 3.14159265358979f / 180.0f;
constexpr uint16_t kAll = 0x3FF;
constexpr float kDt = 0.001f;

JointMap default_map() {
  JointMap m;
  float grid[turbot::core::KappaSpline::kKnots];
  for (float& v : grid) v = prof::kKappaDefaultMm;
  for (int s = 0; s < 3; ++s) m.set_kappa(s, grid);
  return m;
}

void to_array(const JointVector& q, float (&out)[10]) {
  for (int j = 0; j < 10; ++j) out[j] = q[j];
}

// Every joint at rest at q (position = stop = target).
GuardSnapshot at_rest(const float (&q)[10]) {
  GuardSnapshot g;
  for (int j = 0; j < 10; ++j) g.position_mm[j] = g.stop_mm[j] = g.target_mm[j] = q[j];
  return g;
}

// Configuration with segment s bent by bend_rad in plane delta, others straight.
void bent(const JointMap& m, int s, float bend_rad, float delta, float q_ins, float (&out)[10]) {
  Configuration psi;
  psi.theta_rad[s] = kHalfPi - bend_rad;
  psi.delta_rad[s] = delta;
  psi.q_ins_mm = q_ins;
  to_array(m.map(psi), out);
}

void test_bend_from_joints() {
  // u = kappa |theta - pi/2| for every segment and plane (Eq. 4.1 inverted),
  // segment 3 with segment 2 bent too (its actuators carry segment 2's).
  const JointMap m = default_map();
  for (int s = 0; s < 3; ++s) {
    for (float bend_deg : {0.5f, 10.0f, 60.0f}) {
      for (float delta : {0.0f, 0.7f, 2.1f, -2.9f}) {
        Configuration psi;
        psi.theta_rad[s] = kHalfPi - bend_deg * kDeg;
        psi.delta_rad[s] = delta;
        if (s == 2) {
          psi.theta_rad[1] = kHalfPi - 40.0f * kDeg;
          psi.delta_rad[1] = 1.0f;
        }
        float q[10];
        to_array(m.map(psi), q);
        const float expect = prof::kKappaDefaultMm * bend_deg * kDeg;
        CHECK_NEAR(MotionGuard::bend_mm(s, q), expect, 2e-6f + 1e-5f * expect);
        // The other segments read their own bends only.
        if (s == 0)
          CHECK_NEAR(MotionGuard::bend_mm(1, q) + MotionGuard::bend_mm(2, q), 0.0f, 1e-6f);
        if (s == 2) {
          CHECK_NEAR(MotionGuard::bend_mm(1, q), prof::kKappaDefaultMm * 40.0f * kDeg, 1e-5f);
        }
      }
    }
  }
  // Common mode (all three backbones alike) is a length change, no bend.
  float q[10] = {0.7f, 0.7f, 0.7f, -1.1f, -1.1f, -1.1f, -1.1f, -1.1f, -1.1f, 3.0f};
  for (int s = 0; s < 3; ++s) CHECK_NEAR(MotionGuard::bend_mm(s, q), 0.0f, 1e-6f);
  // One backbone alone by d bends its segment by 2/3 d.
  q[0] += 0.6f;
  CHECK_NEAR(MotionGuard::bend_mm(0, q), 0.4f, 1e-6f);
  // The tolerance is 0.17 deg of bend at kappa = r.
  CHECK(MotionGuard::kStraightBendMm / prof::kGeometryPitchRadiusMm < 0.18f * kDeg);
  CHECK(MotionGuard::kStraightBendMm / prof::kGeometryPitchRadiusMm > 0.16f * kDeg);
}

void test_sheath_depths() {
  CHECK_NEAR(MotionGuard::sheath_depth_mm(0), 0.0f, 0.0f);
  CHECK_NEAR(MotionGuard::sheath_depth_mm(1), prof::kGeometrySegmentLengthsMm[0], 0.0f);
  CHECK_NEAR(MotionGuard::sheath_depth_mm(2),
             prof::kGeometrySegmentLengthsMm[0] + prof::kGeometrySegmentLengthsMm[1], 0.0f);
}

void test_acceptance_creates_no_violation() {
  const JointMap m = default_map();
  float straight_out[10];
  bent(m, 0, 0.0f, 0.0f, 5.0f, straight_out);
  float t[10];
  // Bending outside the sheath: accepted.
  bent(m, 0, 60.0f * kDeg, 0.0f, 5.0f, t);
  CHECK_EQ(MotionGuard::check_targets(at_rest(straight_out), t, kAll), 0);
  // Bent at rest at +5: retracting to -10 (a stage jog) is refused, segment 1.
  float here[10];
  bent(m, 0, 60.0f * kDeg, 0.0f, 5.0f, here);
  float jog[10];
  for (int j = 0; j < 10; ++j) jog[j] = here[j];
  jog[9] = -10.0f;
  CHECK_EQ(MotionGuard::check_targets(at_rest(here), jog, kAll), 1);
  // ... to +0.5: accepted (segment 1's base stays out).
  jog[9] = 0.5f;
  CHECK_EQ(MotionGuard::check_targets(at_rest(here), jog, kAll), 0);
  // Stage at -5 straight: a backbone jog of joint 0 by -0.6 refused (segment 1).
  float in5[10];
  bent(m, 0, 0.0f, 0.0f, -5.0f, in5);
  for (int j = 0; j < 10; ++j) jog[j] = in5[j];
  jog[0] = -0.6f;
  CHECK_EQ(MotionGuard::check_targets(at_rest(in5), jog, kAll), 1);
  // Joint 3 at -5: bends segments 2 and 3, neither sheathed yet: accepted.
  for (int j = 0; j < 10; ++j) jog[j] = in5[j];
  jog[3] = 0.6f;
  CHECK_EQ(MotionGuard::check_targets(at_rest(in5), jog, kAll), 0);
  // At -25 segment 2's base is inside: refused (segment 2).
  float in25[10];
  bent(m, 0, 0.0f, 0.0f, -25.0f, in25);
  for (int j = 0; j < 10; ++j) jog[j] = in25[j];
  jog[3] = 0.6f;
  CHECK_EQ(MotionGuard::check_targets(at_rest(in25), jog, kAll), 2);
  // At -45 segment 3's: a segment-3 actuator refused (segment 3); moving all
  // three of segment 2 alike (common mode) is no bend: accepted.
  float in45[10];
  bent(m, 0, 0.0f, 0.0f, -45.0f, in45);
  for (int j = 0; j < 10; ++j) jog[j] = in45[j];
  jog[6] = 0.3f;
  CHECK_EQ(MotionGuard::check_targets(at_rest(in45), jog, kAll), 3);
  for (int j = 0; j < 10; ++j) jog[j] = in45[j];
  jog[3] = jog[4] = jog[5] = 0.3f;
  jog[6] = jog[7] = jog[8] = 0.3f;
  CHECK_EQ(MotionGuard::check_targets(at_rest(in45), jog, kAll), 0);
  // Within the tolerance is straight.
  for (int j = 0; j < 10; ++j) jog[j] = in5[j];
  jog[0] = 1.4f * MotionGuard::kStraightBendMm;  // bend 2/3 of that
  CHECK_EQ(MotionGuard::check_targets(at_rest(in5), jog, kAll), 0);
  jog[0] = 1.6f * MotionGuard::kStraightBendMm;
  CHECK_EQ(MotionGuard::check_targets(at_rest(in5), jog, kAll), 1);
  // Not judged while the joints it depends on are not homed.
  for (int j = 0; j < 10; ++j) jog[j] = in5[j];
  jog[0] = -0.6f;
  CHECK_EQ(MotionGuard::check_targets(at_rest(in5), jog, kAll & ~0x1u), 0);
}

void test_acceptance_sees_stops_and_motion() {
  const JointMap m = default_map();
  // Segment 1 bent 60 deg at +0.05 (at rest): one group to "straight, -3" is
  // refused: the backbones straighten slower than the stage retracts.
  float here[10];
  bent(m, 0, 60.0f * kDeg, 0.0f, 0.05f, here);
  float t[10];
  bent(m, 0, 0.0f, 0.0f, -3.0f, t);
  CHECK_EQ(MotionGuard::check_targets(at_rest(here), t, kAll), 1);
  // Straight first at +0.05, then down: accepted.
  bent(m, 0, 0.0f, 0.0f, 0.05f, t);
  CHECK_EQ(MotionGuard::check_targets(at_rest(here), t, kAll), 0);
  // The backbones still on their way to straight (stop point bent): refused.
  float straight[10];
  bent(m, 0, 0.0f, 0.0f, 0.05f, straight);
  GuardSnapshot moving = at_rest(straight);
  for (int j = 0; j < 3; ++j) moving.stop_mm[j] = here[j];
  bent(m, 0, 0.0f, 0.0f, -3.0f, t);
  CHECK_EQ(MotionGuard::check_targets(moving, t, kAll), 1);
  // A bend while the stage retracts: judged where the stage would stop.
  GuardSnapshot retracting = at_rest(straight);
  retracting.position_mm[9] = 0.3f;
  retracting.stop_mm[9] = MotionGuard::stopping_point_mm(9, 0.3f, -10.0f, kDt);
  CHECK(retracting.stop_mm[9] < 0.0f);
  retracting.target_mm[9] = 0.0f;
  bent(m, 0, 20.0f * kDeg, 0.0f, 0.0f, t);
  CHECK_EQ(MotionGuard::check_targets(retracting, t, kAll), 1);
  // At rest on the boundary: accepted (the band absorbs float rounding).
  GuardSnapshot on_boundary = at_rest(straight);
  on_boundary.position_mm[9] = on_boundary.stop_mm[9] = on_boundary.target_mm[9] = -0.5e-4f;
  CHECK_EQ(MotionGuard::check_targets(on_boundary, t, kAll), 0);
}

void test_way_out_always_allowed() {
  // A violation already there (bent 30 deg at -5): straightening, bending
  // less, extending the stage are accepted; more bend or deeper is refused.
  const JointMap m = default_map();
  float here[10];
  bent(m, 0, 30.0f * kDeg, 0.5f, -5.0f, here);
  const GuardSnapshot g = at_rest(here);
  float t[10];
  bent(m, 0, 0.0f, 0.0f, -5.0f, t);
  CHECK_EQ(MotionGuard::check_targets(g, t, kAll), 0);
  bent(m, 0, 10.0f * kDeg, 0.5f, -5.0f, t);
  CHECK_EQ(MotionGuard::check_targets(g, t, kAll), 0);
  bent(m, 0, 30.0f * kDeg, 0.5f, 2.0f, t);
  CHECK_EQ(MotionGuard::check_targets(g, t, kAll), 0);
  bent(m, 0, 40.0f * kDeg, 0.5f, -5.0f, t);
  CHECK_EQ(MotionGuard::check_targets(g, t, kAll), 1);
  bent(m, 0, 0.0f, 0.0f, -6.0f, t);
  CHECK_EQ(MotionGuard::check_targets(g, t, kAll), 1);
  // Re-sending the state in force changes nothing: accepted.
  CHECK_EQ(MotionGuard::check_targets(g, here, kAll), 0);
}

void test_stage_wall() {
  const JointMap m = default_map();
  float q[10];
  int seg = -1;
  bent(m, 0, 0.0f, 0.0f, 3.0f, q);
  CHECK(MotionGuard::stage_wall_mm(at_rest(q), kAll, &seg) < -1e29f);
  CHECK_EQ(seg, 0);
  bent(m, 0, 5.0f * kDeg, 0.0f, 3.0f, q);
  CHECK_NEAR(MotionGuard::stage_wall_mm(at_rest(q), kAll, &seg), 0.0f, 0.0f);
  CHECK_EQ(seg, 1);
  bent(m, 1, 5.0f * kDeg, 0.0f, 3.0f, q);  // segment 3 (q3 - q2) stays straight
  CHECK_NEAR(MotionGuard::stage_wall_mm(at_rest(q), kAll, &seg), -18.0f, 0.0f);
  CHECK_EQ(seg, 2);
  bent(m, 2, 5.0f * kDeg, 0.0f, 3.0f, q);
  CHECK_NEAR(MotionGuard::stage_wall_mm(at_rest(q), kAll, &seg), -38.0f, 0.0f);
  CHECK_EQ(seg, 3);
  // A bend only in the target (commanded, not there yet) sets the wall too.
  float straight[10];
  bent(m, 0, 0.0f, 0.0f, 3.0f, straight);
  GuardSnapshot g = at_rest(straight);
  bent(m, 0, 5.0f * kDeg, 0.0f, 3.0f, q);
  for (int j = 0; j < 3; ++j) g.target_mm[j] = q[j];
  CHECK_NEAR(MotionGuard::stage_wall_mm(g, kAll, &seg), 0.0f, 0.0f);
}

void test_tick_backstop() {
  const JointMap m = default_map();
  float before[10];
  float after[10];
  bent(m, 0, 1.0f * kDeg, 0.0f, -5.0f, before);
  bent(m, 0, 1.1f * kDeg, 0.0f, -5.0f, after);
  CHECK_EQ(MotionGuard::check_tick(before, after, -5.0f, kAll), 1);
  CHECK_EQ(MotionGuard::check_tick(after, before, -5.0f, kAll), 0);  // straightening
  bent(m, 0, 1.0f * kDeg, 0.0f, 5.0f, before);
  bent(m, 0, 1.1f * kDeg, 0.0f, 5.0f, after);
  CHECK_EQ(MotionGuard::check_tick(before, after, 5.0f, kAll), 0);   // outside
  CHECK_EQ(MotionGuard::check_tick(before, after, -0.1f, kAll), 1);  // will stop inside
}

void test_stop_deceleration() {
  // The profile's stop deceleration: positive for every joint, and the
  // guard's stopping point is exactly where a shaper braking at it rests.
  for (int j = 0; j < 10; ++j) {
    CHECK(MotionGuard::stop_decel_mm_s2(j) > 0.0f);
    CHECK_NEAR(MotionGuard::stop_decel_mm_s2(j), prof::kJoint[j].stop_decel_mm_s2, 0.0f);
    turbot::core::SetpointShaper sh;
    sh.reset(0.0f);
    turbot::core::ShapingLimits run;
    run.max_speed_mm_s = prof::kJoint[j].max_speed_mm_s;
    run.max_accel_mm_s2 = prof::kJoint[j].max_accel_mm_s2;
    for (int k = 0; k < 2000; ++k) sh.update(1000.0f, 0.0f, run, kDt);
    const float stop = MotionGuard::stopping_point_mm(j, sh.position_mm(), sh.velocity_mm_s(), kDt);
    CHECK_NEAR(stop, sh.stopping_point_mm(MotionGuard::stop_decel_mm_s2(j), kDt), 1e-4f);
    turbot::core::ShapingLimits brake = run;
    brake.max_accel_mm_s2 = MotionGuard::stop_decel_mm_s2(j);
    float worst = -1e30f;
    for (int k = 0; k < 2000; ++k) {
      sh.update(stop, 0.0f, brake, kDt);
      worst = std::fmax(worst, sh.position_mm());
    }
    CHECK_NEAR(sh.position_mm(), stop, 1e-4f);
    CHECK(worst <= stop + 1e-4f);
  }
}

void test_safety_parameters() {
  for (int j = 0; j < 10; ++j) {
    CHECK(MotionGuard::is_safety_param(params::kPidKp + j));
    CHECK(MotionGuard::is_safety_param(params::kPidKi + j));
    CHECK(MotionGuard::is_safety_param(params::kPidKd + j));
    CHECK(MotionGuard::is_safety_param(params::kPidKdFilterHz + j));
    CHECK(MotionGuard::is_safety_param(params::kVelocityFf + j));
    CHECK(MotionGuard::is_safety_param(params::kMaxAccelMmS2 + j));
    CHECK(MotionGuard::is_safety_param(params::kFollowingErrorTripMm + j));
    CHECK(MotionGuard::is_safety_param(params::kEffortLimitPct + j));
    CHECK(!MotionGuard::is_safety_param(params::kMaxSpeedMmS + j));
    CHECK(!MotionGuard::is_safety_param(params::kBacklashLambdaPosMm + j));
    CHECK(MotionGuard::is_backlash_param(params::kBacklashMode + j));
    CHECK(MotionGuard::is_backlash_param(params::kBacklashA4PerMm + j));
  }
  CHECK(MotionGuard::is_safety_param(params::kWatchdogTimeoutMs));
  CHECK(MotionGuard::is_safety_param(params::kHostHeartbeatTimeoutMs));
  CHECK(!MotionGuard::is_safety_param(params::kJointStatusPeriodMs));
  CHECK(!MotionGuard::is_safety_param(params::kKappa));
}

}  // namespace

int main() {
  test_bend_from_joints();
  test_sheath_depths();
  test_acceptance_creates_no_violation();
  test_acceptance_sees_stops_and_motion();
  test_way_out_always_allowed();
  test_stage_wall();
  test_tick_backstop();
  test_stop_deceleration();
  test_safety_parameters();
  return check::finish("test_core_motion_guard");
}
