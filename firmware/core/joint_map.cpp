#include "core/joint_map.h"

#include <cmath>

namespace turbot::core {
namespace {

constexpr float kHalfPi = kStraightThetaRad;
constexpr float kCosThird = -0.5f;               // cos(2 pi / 3) = cos(4 pi / 3)
constexpr float kSinThird = 0.866025403784439f;  // sin(2 pi / 3) = -sin(4 pi / 3)

}  // namespace

void JointMap::set_kappa(int segment, const float* grid) { kappa_[segment].build(grid); }

Eigen::Vector3f JointMap::segment_joints(int segment, float theta_rad, float delta_rad) const {
  const float bend = kappa_[segment].eval(theta_rad, delta_rad) * (theta_rad - kHalfPi);
  // cos(delta + (j-1) 2pi/3) by angle addition: one cos and one sin for the
  // three backbones instead of three cosines (transcendentals are the cost of
  // this map on a Cortex-M4F).
  const float c = std::cos(delta_rad);
  const float s = std::sin(delta_rad);
  Eigen::Vector3f q;
  q[0] = bend * c;
  q[1] = bend * (c * kCosThird - s * kSinThird);
  q[2] = bend * (c * kCosThird + s * kSinThird);
  return q;
}

JointVector JointMap::map(const Configuration& psi) const {
  JointVector q;
  const Eigen::Vector3f q1 = segment_joints(0, psi.theta_rad[0], psi.delta_rad[0]);
  const Eigen::Vector3f q2 = segment_joints(1, psi.theta_rad[1], psi.delta_rad[1]);
  const Eigen::Vector3f q3 = q2 + segment_joints(2, psi.theta_rad[2], psi.delta_rad[2]);
  q.segment<3>(0) = q1;
  q.segment<3>(3) = q2;
  q.segment<3>(6) = q3;
  q[9] = psi.q_ins_mm;
  return q;
}

}  // namespace turbot::core
