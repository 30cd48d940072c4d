// Measured configuration from the measured joints (seed Eq. 4.3 with the
// regularised pseudo-inverse of Eq. 4.4, epsilon = 1e-7), per segment;
// segment 3 after subtracting segment 2's joints (its actuators carry segment
// 2's motion, joint_map.h).
//
// Closed form. Writing u = kappa (theta - pi/2), X = u cos(delta),
// Y = u sin(delta), the map of one segment is linear in (X, Y):
//   q_j = X cos(phi_j) - Y sin(phi_j),   phi_j = (j-1) 2pi/3,
// i.e. q = A [X Y]^T with a constant 3x2 Jacobian A. Eq. 4.4 then gives the
// constant pseudo-inverse (A^T A + eps I)^-1 A^T, computed once with Eigen;
// the fit costs 6 multiply-adds per segment. Because (theta, delta) ->
// (X, Y) is one-to-one on the workspace (theta <= pi/2), this is the
// least-squares solution in (theta, delta) too, even with kappa varying:
//   delta = atan2(-Y, -X),  and theta solves kappa(theta, delta) (pi/2 - theta)
//   = sqrt(X^2 + Y^2) (three Newton steps on the spline, from kappa's last
//   value).
// Conventions: theta <= pi/2 is reported (theta > pi/2 is the same shape
// with delta + pi); when the segment is straight (sqrt(X^2 + Y^2) < 1e-6 mm)
// delta is not observable and the previous estimate is kept. The residual is
// the RMS of q - A [X Y]^T: the common-mode part no bend can explain (a
// stretched line, a homing offset, backlash).
#pragma once

#include <Eigen/Core>

#include "core/joint_map.h"

namespace turbot::core {

struct SegmentEstimate {
  float theta_rad = kStraightThetaRad;
  float delta_rad = 0.0f;
  float residual_mm = 0.0f;
};

class ConfigEstimator {
 public:
  static constexpr float kEpsilon = 1e-7f;  // seed Eq. 4.4

  ConfigEstimator();
  // q: the ten measured joints (mm). Updates the three segment estimates.
  void update(const JointMap& map, const JointVector& q_mm);
  const SegmentEstimate& segment(int s) const { return segment_[s]; }
  // One segment from its own three joints (segment 3: already minus segment 2).
  SegmentEstimate estimate_segment(const KappaSpline& kappa, const Eigen::Vector3f& q,
                                   const SegmentEstimate& previous) const;

 private:
  Eigen::Matrix<float, 3, 2> a_;
  Eigen::Matrix<float, 2, 3> pinv_;
  SegmentEstimate segment_[3];
};

}  // namespace turbot::core
