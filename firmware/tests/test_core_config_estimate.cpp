// Measured configuration by least squares (Eq. 4.3/4.4): inverts the map,
// with the default and with a configuration-dependent kappa; residual.
#include <cmath>

#include "check.h"
#include "core/config_estimate.h"
#include "turbot_profile.h"

using turbot::core::ConfigEstimator;
using turbot::core::Configuration;
using turbot::core::JointMap;
using turbot::core::JointVector;
using turbot::core::KappaSpline;

namespace {

constexpr float kPi = 3.14159265f;

float angle_diff(float a, float b) {
  float d = std::fmod(a - b, 2.0f * kPi);
  if (d > kPi) d -= 2.0f * kPi;
  if (d < -kPi) d += 2.0f * kPi;
  return d;
}

void check_inverts(const JointMap& m, const char* label) {
  ConfigEstimator est;
  float worst_theta = 0.0f;
  float worst_delta = 0.0f;
  float worst_residual = 0.0f;
  for (int k = 0; k < 60; ++k) {
    Configuration psi;
    for (int s = 0; s < 3; ++s) {
      psi.theta_rad[s] =
          kPi / 6.0f + (kPi / 3.0f - 0.02f) * static_cast<float>((k * (s + 3)) % 17) / 16.0f;
      psi.delta_rad[s] = -kPi + 2.0f * kPi * static_cast<float>((k * (2 * s + 5)) % 23) / 23.0f;
    }
    psi.q_ins_mm = 3.0f;
    const JointVector q = m.map(psi);
    est.update(m, q);
    for (int s = 0; s < 3; ++s) {
      worst_theta = std::fmax(worst_theta, std::fabs(est.segment(s).theta_rad - psi.theta_rad[s]));
      if (psi.theta_rad[s] < kPi / 2.0f - 0.05f) {
        worst_delta = std::fmax(worst_delta,
                                std::fabs(angle_diff(est.segment(s).delta_rad, psi.delta_rad[s])));
      }
      worst_residual = std::fmax(worst_residual, est.segment(s).residual_mm);
    }
  }
  std::printf("%s: worst theta %.3g rad, delta %.3g rad, residual %.3g mm\n", label,
              static_cast<double>(worst_theta), static_cast<double>(worst_delta),
              static_cast<double>(worst_residual));
  // Float arithmetic on ~2 mm joints: micro-radian level.
  CHECK(worst_theta < 2e-5f);
  CHECK(worst_delta < 1e-4f);
  CHECK(worst_residual < 1e-6f);
}

void test_default_kappa() {
  JointMap m;
  float grid[KappaSpline::kKnots];
  for (float& v : grid) v = turbot::profile::kKappaDefaultMm;
  for (int s = 0; s < 3; ++s) m.set_kappa(s, grid);
  check_inverts(m, "default kappa");
}

void test_varying_kappa() {
  // kappa depending on theta and delta (like a calibrated grid): the
  // estimate still inverts the map exactly (Newton on the spline).
  JointMap m;
  for (int s = 0; s < 3; ++s) {
    float grid[KappaSpline::kKnots];
    for (int it = 0; it < 13; ++it) {
      for (int id = 0; id < 12; ++id) {
        grid[it * 12 + id] =
            1.725f * (1.0f + 0.25f * static_cast<float>(12 - it) / 12.0f) +
            0.1f * std::cos(static_cast<float>(id) * kPi / 6.0f + static_cast<float>(s));
      }
    }
    m.set_kappa(s, grid);
  }
  check_inverts(m, "varying kappa");
}

void test_residual_and_straight() {
  JointMap m;
  float grid[KappaSpline::kKnots];
  for (float& v : grid) v = 1.725f;
  for (int s = 0; s < 3; ++s) m.set_kappa(s, grid);
  ConfigEstimator est;
  Configuration psi;
  psi.theta_rad[0] = 1.0f;
  psi.delta_rad[0] = 0.5f;
  JointVector q = m.map(psi);
  est.update(m, q);
  CHECK_NEAR(est.segment(0).delta_rad, 0.5f, 1e-5f);
  // A common-mode error (all three lines 10 um longer) is no bend: the fit
  // is unchanged and the residual is exactly that 10 um.
  q.segment<3>(0).array() += 0.010f;
  est.update(m, q);
  CHECK_NEAR(est.segment(0).theta_rad, 1.0f, 2e-5f);
  CHECK_NEAR(est.segment(0).residual_mm, 0.010f, 1e-6f);
  // Straight: delta unobservable, the previous estimate is kept.
  q.setZero();
  est.update(m, q);
  CHECK_NEAR(est.segment(0).theta_rad, kPi / 2.0f, 1e-6f);
  CHECK_NEAR(est.segment(0).delta_rad, 0.5f, 1e-5f);
  // Segment 3 is estimated after subtracting segment 2: bending segment 2
  // alone leaves segment 3 straight.
  Configuration p2;
  p2.theta_rad[1] = 0.8f;
  p2.delta_rad[1] = -1.0f;
  est.update(m, m.map(p2));
  CHECK_NEAR(est.segment(1).theta_rad, 0.8f, 2e-5f);
  CHECK_NEAR(est.segment(2).theta_rad, kPi / 2.0f, 1e-5f);
}

}  // namespace

int main() {
  test_default_kappa();
  test_varying_kappa();
  test_residual_and_straight();
  return check::finish("test_core_config_estimate");
}
