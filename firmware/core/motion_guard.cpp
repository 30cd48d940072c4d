#include "core/motion_guard.h"

#include <cmath>

#include "turbot_params.h"
#include "turbot_profile.h"

namespace turbot::core {
namespace {

constexpr float kTwoThirds = 2.0f / 3.0f;
constexpr float kInvSqrt3 = 0.577350269189626f;
constexpr float kNoWall = -1e30f;

// Plain comparisons: fminf/fmaxf are library calls on the Cortex-M4F (no
// VMINNM), and no NaN reaches these (positions come out of the shaper).
inline float lo(float a, float b) { return a < b ? a : b; }
inline float hi(float a, float b) { return a > b ? a : b; }
inline float max3(float a, float b, float c) { return hi(a, hi(b, c)); }

constexpr float kStraightSq = MotionGuard::kStraightBendMm * MotionGuard::kStraightBendMm;

// Squared bend amplitude (no square root on the per-tick path).
float bend_sq(int s, const float (&q)[hal::kJointCount]) {
  float q1 = q[3 * s];
  float q2 = q[3 * s + 1];
  float q3 = q[3 * s + 2];
  if (s == 2) {
    q1 -= q[3];
    q2 -= q[4];
    q3 -= q[5];
  }
  const float x = kTwoThirds * (q1 - 0.5f * (q2 + q3));
  const float y = (q3 - q2) * kInvSqrt3;
  return x * x + y * y;
}

bool bent_anywhere(int s, const GuardSnapshot& g) {
  return bend_sq(s, g.position_mm) > kStraightSq || bend_sq(s, g.stop_mm) > kStraightSq ||
         bend_sq(s, g.target_mm) > kStraightSq;
}

bool in_block(int index, int base) { return index >= base && index < base + hal::kJointCount; }

}  // namespace

float MotionGuard::sheath_depth_mm(int s) {
  float depth = 0.0f;
  for (int i = 0; i < s; ++i) depth += profile::kGeometrySegmentLengthsMm[i];
  return depth;
}

float MotionGuard::bend_mm(int s, const float (&q)[kJoints]) { return std::sqrt(bend_sq(s, q)); }

uint16_t MotionGuard::segment_joints_mask(int s) {
  const uint16_t own = static_cast<uint16_t>(0x7u << (3 * s));
  return s == 2 ? static_cast<uint16_t>(own | 0x38u) : own;
}

bool MotionGuard::judged(int s, uint16_t homed_mask) {
  const uint16_t need = static_cast<uint16_t>(segment_joints_mask(s) | (1u << kStage));
  return (homed_mask & need) == need;
}

int MotionGuard::check_targets(const GuardSnapshot& now, const float (&new_target_mm)[kJoints],
                               uint16_t homed_mask) {
  const float stage_low =
      lo(now.position_mm[kStage], lo(now.stop_mm[kStage], new_target_mm[kStage]));
  for (int s = 0; s < 3; ++s) {
    if (!judged(s, homed_mask)) continue;
    if (!(stage_low < -sheath_depth_mm(s) - kSheathBandMm)) continue;
    const float target_bend = bend_mm(s, new_target_mm);
    const float bend = max3(bend_mm(s, now.position_mm), bend_mm(s, now.stop_mm), target_bend);
    if (!(bend > kStraightBendMm)) continue;
    // Bent and sheathed afterwards: accepted only as a way out.
    const float old_target_bend = bend_mm(s, now.target_mm);
    const bool bend_not_increased = target_bend <= hi(kStraightBendMm, old_target_bend) + kSlackMm;
    const bool stage_not_lowered = new_target_mm[kStage] >= now.target_mm[kStage] - kSlackMm;
    if (!(bend_not_increased && stage_not_lowered)) return s + 1;
  }
  return 0;
}

float MotionGuard::stage_wall_mm(const GuardSnapshot& now, uint16_t homed_mask, int* segment) {
  *segment = 0;
  for (int s = 0; s < 3; ++s) {
    if (!judged(s, homed_mask)) continue;
    if (bent_anywhere(s, now)) {
      *segment = s + 1;
      return -sheath_depth_mm(s);
    }
  }
  return kNoWall;
}

int MotionGuard::check_tick(const float (&before_mm)[kJoints], const float (&after_mm)[kJoints],
                            float stage_stop_mm, uint16_t homed_mask) {
  const float stage_low = lo(after_mm[kStage], stage_stop_mm);
  for (int s = 0; s < 3; ++s) {
    if (!(stage_low < -sheath_depth_mm(s) - kSheathBandMm)) break;  // deeper ones neither
    if (!judged(s, homed_mask)) continue;
    const float bend = bend_sq(s, after_mm);
    if (bend > kStraightSq && std::sqrt(bend) > bend_mm(s, before_mm) + kSlackMm) return s + 1;
  }
  return 0;
}

bool MotionGuard::is_safety_param(int index) {
  if (index == params::kWatchdogTimeoutMs || index == params::kHostHeartbeatTimeoutMs) return true;
  return in_block(index, params::kPidKp) || in_block(index, params::kPidKi) ||
         in_block(index, params::kPidKd) || in_block(index, params::kPidKdFilterHz) ||
         in_block(index, params::kVelocityFf) || in_block(index, params::kMaxAccelMmS2) ||
         in_block(index, params::kFollowingErrorTripMm) || in_block(index, params::kEffortLimitPct);
}

bool MotionGuard::is_backlash_param(int index) {
  return in_block(index, params::kBacklashMode) || in_block(index, params::kBacklashLambdaPosMm) ||
         in_block(index, params::kBacklashLambdaNegMm) ||
         in_block(index, params::kBacklashA1PerMm) || in_block(index, params::kBacklashA2PerMm) ||
         in_block(index, params::kBacklashA3PerMm) || in_block(index, params::kBacklashA4PerMm);
}

bool MotionGuard::differs(const float* a, const float* b, bool (*pred)(int)) {
  for (int i = 0; i < params::kCount; ++i) {
    // Bitwise inequality: a NaN never reaches the array (check_param).
    if (pred(i) && a[i] != b[i]) return true;
  }
  return false;
}

}  // namespace turbot::core
