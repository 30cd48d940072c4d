#include "core/config_estimate.h"

#include <Eigen/LU>
#include <cmath>

namespace turbot::core {
namespace {

constexpr float kHalfPi = kStraightThetaRad;
constexpr float kThirdTurn = 2.09439510239f;
constexpr float kStraightMm = 1e-6f;
constexpr int kNewtonSteps = 3;

}  // namespace

ConfigEstimator::ConfigEstimator() {
  for (int j = 0; j < 3; ++j) {
    const float phi = static_cast<float>(j) * kThirdTurn;
    a_(j, 0) = std::cos(phi);
    a_(j, 1) = -std::sin(phi);
  }
  const Eigen::Matrix2f normal = a_.transpose() * a_ + kEpsilon * Eigen::Matrix2f::Identity();
  pinv_ = normal.inverse() * a_.transpose();
}

SegmentEstimate ConfigEstimator::estimate_segment(const KappaSpline& kappa,
                                                  const Eigen::Vector3f& q,
                                                  const SegmentEstimate& previous) const {
  SegmentEstimate out = previous;
  const Eigen::Vector2f xy = pinv_ * q;
  const Eigen::Vector3f residual = q - a_ * xy;
  out.residual_mm = std::sqrt(residual.squaredNorm() / 3.0f);

  const float rho = xy.norm();
  if (rho < kStraightMm) {
    out.theta_rad = kHalfPi;
    return out;  // delta unobservable: keep the previous one
  }
  out.delta_rad = std::atan2(-xy[1], -xy[0]);

  // Solve g(theta) = kappa(theta, delta) (pi/2 - theta) - rho = 0.
  float theta = kHalfPi - rho / kappa.eval(previous.theta_rad, out.delta_rad);
  for (int i = 0; i < kNewtonSteps; ++i) {
    float dk_dtheta = 0.0f;
    const float k = kappa.eval(theta, out.delta_rad, &dk_dtheta, nullptr);
    const float g = k * (kHalfPi - theta) - rho;
    const float dg = dk_dtheta * (kHalfPi - theta) - k;
    if (dg >= -1e-6f) break;  // kappa would have to fall faster than 1/x: not a workspace
    theta -= g / dg;
  }
  out.theta_rad = theta;
  return out;
}

void ConfigEstimator::update(const JointMap& map, const JointVector& q_mm) {
  const Eigen::Vector3f q1 = q_mm.segment<3>(0);
  const Eigen::Vector3f q2 = q_mm.segment<3>(3);
  const Eigen::Vector3f q3 = q_mm.segment<3>(6) - q2;
  segment_[0] = estimate_segment(map.kappa(0), q1, segment_[0]);
  segment_[1] = estimate_segment(map.kappa(1), q2, segment_[1]);
  segment_[2] = estimate_segment(map.kappa(2), q3, segment_[2]);
}

}  // namespace turbot::core
