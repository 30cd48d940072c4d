// Homing against the plant: the Homing logic reads the plant's pots and
// encoders through PlantHal and a minimal position loop (standing in for the
// control core) drives the moves it requests. Clean, noisy, stuck and
// disconnected pots; a jammed drive; offset accuracy vs the backbone truth;
// repeatability over 20 seeds; the pot/encoder monitor after homing.
#include <cmath>
#include <cstdio>

#include "check.h"
#include "core/codes.h"
#include "core/homing.h"
#include "core/pot_monitor.h"
#include "core/units.h"
#include "sim/sim_hal.h"

using turbot::core::Homing;
using turbot::core::HomingInputs;
using turbot::core::HomingOutputs;
using turbot::core::HomingPhase;
using turbot::sim::Plant;
using turbot::sim::PlantHal;
using turbot::sim::PlantOptions;
using turbot::sim::PotFault;
namespace code = turbot::core::code;
namespace prof = turbot::profile;

namespace {

constexpr int kJ = 10;
constexpr float kDt = 1e-3f;
constexpr double kPi = 3.14159265358979323846;

// A minimal joint loop (PI + velocity feedforward on the encoder, trapezoidal
// setpoint), in raw encoder coordinates until homing publishes the offset.
struct Rig {
  Plant plant;
  PlantHal hal{plant};
  Homing homing;
  HomingInputs in;
  HomingOutputs out;
  float t = 0.0f;
  float offset[kJ] = {};
  float sp_raw[kJ] = {};  // setpoint, raw encoder mm
  float v_sp[kJ] = {};
  float integ[kJ] = {};
  bool dead[kJ] = {};            // a jammed/unpowered drive: no duty at all
  float offset_err_mm[kJ] = {};  // homed - carriage truth when the offset is set
  bool offset_seen[kJ] = {};

  explicit Rig(const PlantOptions& o) : plant(o) {
    hal.enable(true);
    for (int j = 0; j < kJ; ++j) sp_raw[j] = raw_mm(j);
  }

  float raw_mm(int j) { return turbot::core::encoder_counts_to_mm(j, hal.count(j)); }

  void tick() {
    for (int j = 0; j < kJ; ++j) {
      in.pot_raw[j] = hal.pot_raw(j);
      in.encoder_raw_mm[j] = raw_mm(j);
    }
    in.now_s = t;
    homing.tick(in, out);
    for (int j = 0; j < kJ; ++j) {
      if (out.set_offset[j]) {
        offset[j] = out.offset_mm[j];
        // The pot reads the nut (the bridge's play is downstream): so does
        // the homed encoder.
        offset_err_mm[j] = in.encoder_raw_mm[j] + offset[j] - plant.motor_side_mm(j);
        offset_seen[j] = true;
      }
      const auto& jp = prof::kJoint[j];
      in.target_reached[j] = false;
      if (out.move[j]) {
        // Trapezoid toward the target (raw coordinates).
        const float target = out.move_target_mm[j] - offset[j];
        const float err = target - sp_raw[j];
        const float a = jp.max_accel_mm_s2;
        const float v_max = std::fmin(out.move_speed_mm_s[j], std::sqrt(2.0f * a * std::fabs(err)));
        const float v_want = err > 0 ? v_max : -v_max;
        const float dv = std::fmax(-a * kDt, std::fmin(a * kDt, v_want - v_sp[j]));
        v_sp[j] += dv;
        if (std::fabs(err) <= std::fabs(v_sp[j]) * kDt || std::fabs(err) < 1e-6f) {
          sp_raw[j] = target;
          v_sp[j] = 0.0f;
        } else {
          sp_raw[j] += v_sp[j] * kDt;
        }
        in.target_reached[j] = sp_raw[j] == target;
      } else {
        v_sp[j] = 0.0f;
      }
      // PI + feedforward: ~150 rad/s position bandwidth for every drive.
      const double g = 2.0 * kPi * jp.gear_ratio / static_cast<double>(jp.lead_mm_per_rev);
      const float v_per_duty =
          static_cast<float>(jp.motor_voltage_v / (jp.motor_torque_constant_nm_a * g));
      const float kp = 150.0f / v_per_duty;
      const float e = sp_raw[j] - raw_mm(j);
      integ[j] += e * kDt;
      const float duty = kp * e + kp * 20.0f * integ[j] + v_sp[j] / v_per_duty;
      hal.set_duty(j, dead[j] ? 0.0f : duty);
    }
    plant.step(kDt);
    t += kDt;
  }

  float run(float limit_s = 15.0f) {
    const float t0 = t;
    while (!homing.finished() && t - t0 < limit_s) tick();
    return t - t0;
  }
};

PlantOptions spread_start(uint64_t seed) {
  PlantOptions o;
  o.seed = seed;
  const float start[kJ] = {0.9f, -0.7f, 0.3f, -1.6f, 0.2f, 1.1f, 3.5f, -2.4f, 0.05f, 20.0f};
  for (int j = 0; j < kJ; ++j) o.initial_backbone_mm[j] = start[j];
  return o;
}

double linearity_mm(int j) {
  return prof::kJoint[j].pot_linearity_pct_fs * 1e-2 * prof::kJoint[j].pot_range_mm;
}

void test_clean() {
  Rig rig(spread_start(7));
  CHECK_EQ(rig.homing.start(0x3FF, false, 0.0f, rig.t), code::kOk);
  const float d = rig.run();
  std::printf("plant homing of all joints: %.3f s (goal <= 3 s)\n", static_cast<double>(d));
  CHECK(rig.homing.finished());
  CHECK(!rig.homing.failed());
  CHECK_EQ(rig.homing.homed_mask(), 0x3FF);
  CHECK(d <= 3.0f);
  double worst_err = 0.0, worst_final = 0.0;
  for (int j = 0; j < kJ; ++j) {
    CHECK(rig.offset_seen[j]);
    // Homed = pot average = nut + linearity error + averaged noise.
    CHECK(std::fabs(rig.offset_err_mm[j]) <= linearity_mm(j) + 0.001);
    worst_err = std::fmax(worst_err, std::fabs(rig.offset_err_mm[j]));
    if (j < 9) {
      // Straight: the carriage within linearity + the dead-zone of q = 0.
      const double tol = linearity_mm(j) + prof::kJoint[j].backlash_mm + 0.002;
      CHECK(std::fabs(rig.plant.backbone_mm(j)) <= tol);
      worst_final = std::fmax(worst_final, std::fabs(rig.plant.backbone_mm(j)));
    }
    CHECK(std::fabs(rig.homing.joint(j).pot_minus_encoder_mm) < 0.05f);
  }
  CHECK_NEAR(rig.plant.backbone_mm(9), 20.0f, linearity_mm(9) + 0.01);  // insertion kept
  float psi[7];
  rig.plant.true_configuration(psi);
  double worst_bend_deg = 0.0;
  for (int s = 0; s < 3; ++s) {
    worst_bend_deg = std::fmax(worst_bend_deg, std::fabs(kPi / 2 - psi[2 * s]) * 180.0 / kPi);
  }
  std::printf(
      "  offset error vs truth <= %.2f um, backbones at straight within %.2f um, "
      "worst true bend %.3f deg\n",
      worst_err * 1e3, worst_final * 1e3, worst_bend_deg);

  // After homing: the pot/encoder monitor stays quiet on a healthy unit...
  turbot::core::PotEncoderMonitor mon;
  float max_err = 0.0f, max_err_ins = 0.0f;
  bool quiet = true;
  for (int k = 0; k < 500; ++k) {
    rig.tick();
    for (int j = 0; j < kJ; ++j) {
      const float pot = turbot::core::pot_raw_to_mm(j, rig.in.pot_raw[j]);
      const float enc = rig.in.encoder_raw_mm[j] + rig.offset[j];
      quiet = quiet && mon.tick(j, pot, enc, kDt) == code::kOk;
      float& m = j < 9 ? max_err : max_err_ins;
      m = std::fmax(m, std::fabs(mon.error_mm(j)));
    }
  }
  CHECK(quiet);
  CHECK(max_err < prof::kJoint[0].pot_encoder_trip_mm);
  CHECK(max_err_ins < 0.5f * prof::kJoint[9].pot_encoder_trip_mm);
  std::printf(
      "  healthy |pot - encoder| after homing: backbones <= %.1f um (trip 100), "
      "insertion <= %.1f um (trip 500)\n",
      static_cast<double>(max_err) * 1e3, static_cast<double>(max_err_ins) * 1e3);
  // ...and trips on the 11th tick of a pot gone open.
  rig.plant.set_pot_fault(2, PotFault::kDisconnected);
  int trip_tick = -1;
  for (int k = 0; k < 50 && trip_tick < 0; ++k) {
    rig.tick();
    const float pot = turbot::core::pot_raw_to_mm(2, rig.in.pot_raw[2]);
    if (mon.tick(2, pot, rig.in.encoder_raw_mm[2] + rig.offset[2], kDt) != 0) trip_tick = k + 1;
  }
  CHECK_EQ(trip_tick, prof::kHomingPotEncoderTripLatencyMs + 1);
}

void test_faulty_pots() {
  PlantOptions o = spread_start(3);
  Rig rig(o);
  (void)rig.hal.pot_raw(4);  // a conversion to freeze
  rig.plant.set_pot_fault(1, PotFault::kNoisy);
  rig.plant.set_pot_fault(4, PotFault::kStuck);
  rig.plant.set_pot_fault(7, PotFault::kDisconnected);
  rig.dead[5] = true;  // this drive never moves: its homing must time out
  CHECK_EQ(rig.homing.start(0x3FF, false, 0.0f, rig.t), code::kOk);
  rig.run();
  CHECK(rig.homing.failed());
  CHECK_EQ(rig.homing.joint(1).result, code::kPotNoisy);
  CHECK_EQ(rig.homing.joint(4).result, code::kPotStuck);
  CHECK_EQ(rig.homing.joint(7).result, code::kPotOutOfRange);
  CHECK_EQ(rig.homing.joint(5).result, code::kHomingTimeout);
  CHECK_EQ(rig.homing.failed_mask(), (1u << 1) | (1u << 4) | (1u << 5) | (1u << 7));
  CHECK_EQ(rig.homing.first_failure(), code::kPotNoisy);
  CHECK_EQ(rig.homing.homed_mask(), 0x3FF & ~((1u << 1) | (1u << 4) | (1u << 5) | (1u << 7)));
  // The failed joints got no offset from a bad pot.
  CHECK(!rig.offset_seen[1]);
  CHECK(!rig.offset_seen[4]);
  CHECK(!rig.offset_seen[7]);
}

void repeatability(bool vary_start) {
  // Same unit, 20 power-ups: seeds change the pot noise and the encoder phase
  // (and, with vary_start, where the joints sit), the pots' linearity error is
  // the part's and stays.
  constexpr int kSeeds = 20;
  double sum[kJ] = {}, sum2[kJ] = {};
  for (int s = 0; s < kSeeds; ++s) {
    PlantOptions o = spread_start(1000 + static_cast<uint64_t>(s));
    if (vary_start) {
      for (int j = 0; j < 9; ++j) {
        o.initial_backbone_mm[j] += 0.1f * static_cast<float>((s * 7 + j * 3) % 11 - 5);
      }
    }
    Rig rig(o);
    rig.homing.start(0x3FF, false, 0.0f, rig.t);
    rig.run();
    for (int j = 0; j < kJ; ++j) {
      sum[j] += rig.offset_err_mm[j];
      sum2[j] += rig.offset_err_mm[j] * rig.offset_err_mm[j];
    }
  }
  double worst = 0.0;
  int worst_j = 0;
  for (int j = 0; j < kJ; ++j) {
    const double m = sum[j] / kSeeds;
    const double sigma_um = std::sqrt(std::fmax(0.0, sum2[j] / kSeeds - m * m)) * 1e3;
    if (sigma_um > worst) {
      worst = sigma_um;
      worst_j = j;
    }
  }
  std::printf("homing repeatability over %d seeds%s: worst sigma %.3f um (joint %d; goal <= 2)\n",
              kSeeds, vary_start ? " and power-up positions +-0.5 mm" : "", worst, worst_j);
  if (!vary_start) CHECK(worst <= 2.0);
  CHECK(worst > 0.0);
}

}  // namespace

int main() {
  test_clean();
  test_faulty_pots();
  repeatability(false);
  repeatability(true);
  return check::finish("test_sim_homing");
}
