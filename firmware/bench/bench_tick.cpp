// Cost of one Unit::tick() with all ten joints under control: the unit is
// homed on the SIL plant, enabled, and fed a 250 Hz configuration stream
// (every frame path, the interpolator, the joint map, shaping, backlash
// compensation in smooth mode, ten PIDs, the trips, the pot check and the
// telemetry run every tick). Only the tick is timed, never the plant.
//
//   bench_tick [--ticks N] [--no-timing]
//
// prints "ticks N", "tick_ns_median X", "tick_ns_p99 Y", "tick_ns_max Z".
// Under callgrind, --toggle-collect='*measured_tick*' with
// --no-timing counts the instructions of exactly those N ticks.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <vector>

#include "core/e2e.h"
#include "core/param_store.h"
#include "core/unit.h"
#include "sim/plant.h"
#include "sim/sim_hal.h"
#include "turbot_can.h"
#include "turbot_params.h"

namespace {

using turbot::hal::CanFrame;

// The measured ticks go through this one function, so callgrind's
// --toggle-collect can count exactly them (not the homing before).
__attribute__((noinline)) void measured_tick(turbot::core::Unit& unit) { unit.tick(); }

// The HAL the measured ticks see: plant samples taken before the tick,
// duties applied after it, so the count is the core's alone (on the MCU these
// calls are register accesses), not the plant model's noise and trigonometry.
class SnapshotHal : public turbot::hal::Motors,
                    public turbot::hal::Encoders,
                    public turbot::hal::Adc {
 public:
  explicit SnapshotHal(turbot::sim::Plant& plant) : plant_(plant) {}
  void sample() {
    for (int j = 0; j < 10; ++j) {
      counts_[j] = plant_.encoder_count(j);
      pots_[j] = plant_.pot_raw(j);
    }
  }
  void apply() {
    plant_.enable(enabled_);
    for (int j = 0; j < 10; ++j) plant_.set_duty(j, duties_[j]);
  }
  void set_duty(int joint, float duty) override { duties_[joint] = duty; }
  void enable(bool on) override { enabled_ = on; }
  int32_t count(int joint) override { return counts_[joint]; }
  uint16_t pot_raw(int joint) override { return pots_[joint]; }

 private:
  turbot::sim::Plant& plant_;
  int32_t counts_[10] = {};
  uint16_t pots_[10] = {};
  float duties_[10] = {};
  bool enabled_ = false;
};

struct Bench {
  turbot::sim::Plant plant;
  SnapshotHal hal{plant};
  turbot::sim::QueueCan can;
  turbot::sim::ManualClock clock;
  turbot::sim::RamNvm nvm{turbot::core::ParamStore::kRequiredBytes};
  turbot::core::Unit unit;
  uint8_t counter[32] = {};

  void inject(uint32_t id, uint8_t len, const uint8_t* payload, int c = -1) {
    CanFrame f;
    f.id = id;
    f.dlc = len;
    std::memcpy(f.data, payload, 8);
    turbot::e2e::protect(f, c >= 0 ? static_cast<uint8_t>(c) : counter[id >> 6]++);
    can.inject(f);
  }
  void drain() {
    CanFrame f;
    while (can.take_sent(f)) {
    }
  }
  void tick() {
    hal.sample();
    unit.tick();
    hal.apply();
    plant.step(1e-3f);
    drain();
  }
};

}  // namespace

int main(int argc, char** argv) {
  int ticks = 20000;
  bool timing = true;
  for (int i = 1; i < argc; ++i) {
    if (std::strcmp(argv[i], "--ticks") == 0 && i + 1 < argc) ticks = std::atoi(argv[++i]);
    if (std::strcmp(argv[i], "--no-timing") == 0) timing = false;
  }
  static Bench b;
  turbot::hal::Hal hal;
  hal.can = &b.can;
  hal.clock = &b.clock;
  hal.motors = &b.hal;
  hal.encoders = &b.hal;
  hal.adc = &b.hal;
  hal.nvm = &b.nvm;
  if (!b.unit.init(hal, 1)) return 2;
  // Smooth backlash compensation on every joint (the costlier model).
  for (int j = 0; j < 10; ++j) {
    b.unit.write_param(turbot::params::kBacklashMode + j, 2.0f);
    b.unit.write_param(turbot::params::kBacklashLambdaPosMm + j, 0.01f);
    b.unit.write_param(turbot::params::kBacklashLambdaNegMm + j, 0.01f);
  }
  uint8_t buf[8] = {};
  {
    turbot_can_homing_command_t m{};
    m.joint_mask = 0x3FF;
    turbot_can_homing_command_pack(buf, &m, 8);
    b.inject(TURBOT_CAN_HOMING_COMMAND_FRAME_ID, TURBOT_CAN_HOMING_COMMAND_LENGTH, buf);
  }
  auto heartbeat = [&]() {
    turbot_can_host_heartbeat_t m{};
    m.session_id = 1;
    turbot_can_host_heartbeat_pack(buf, &m, 8);
    b.inject(TURBOT_CAN_HOST_HEARTBEAT_FRAME_ID, TURBOT_CAN_HOST_HEARTBEAT_LENGTH, buf);
  };
  for (int k = 0; k < 6000; ++k) {
    b.clock.advance_us(1000);
    b.tick();
    if (k > 10 && b.unit.state() != turbot::core::NodeState::kHoming) break;
  }
  if (b.unit.state() != turbot::core::NodeState::kReady) {
    std::fprintf(stderr, "homing did not reach READY (state %d)\n",
                 static_cast<int>(b.unit.state()));
    return 3;
  }
  heartbeat();
  {
    turbot_can_node_control_t m{};
    m.command = TURBOT_CAN_NODE_CONTROL_COMMAND_START_CHOICE;
    turbot_can_node_control_pack(buf, &m, 8);
    b.inject(TURBOT_CAN_NODE_CONTROL_FRAME_ID, TURBOT_CAN_NODE_CONTROL_LENGTH, buf);
  }
  b.clock.advance_us(1000);
  b.tick();

  std::vector<uint32_t> ns;
  ns.reserve(static_cast<size_t>(ticks));
  uint8_t group = 0;
  const float q_ins = 1.0f;
  for (int k = 0; k < ticks; ++k) {
    if (k % 100 == 0) heartbeat();
    if (k % 4 == 0) {
      // A slow circle of segment 1 and 2, straight out of the sheath.
      // Straight for the first 0.5 s while the insertion leaves the sheath.
      const float t = std::fmax(static_cast<float>(k) * 1e-3f - 0.5f, 0.0f);
      const float theta = 1.5707964f - 0.4f * (1.0f - std::cos(t));
      const uint32_t ids[3] = {TURBOT_CAN_CONFIG_SETPOINT_SEG1_FRAME_ID,
                               TURBOT_CAN_CONFIG_SETPOINT_SEG2_FRAME_ID,
                               TURBOT_CAN_CONFIG_SETPOINT_SEG3_FRAME_ID};
      for (int s = 0; s < 3; ++s) {
        turbot_can_config_setpoint_seg1_t m{};
        m.theta_rad = turbot_can_config_setpoint_seg1_theta_rad_encode(s < 2 ? theta : 1.5707964f);
        m.delta_rad = turbot_can_config_setpoint_seg1_delta_rad_encode(
            std::remainder(0.5f * t - 1.0f, 6.2831853f));
        turbot_can_config_setpoint_seg1_pack(buf, &m, 8);
        b.inject(ids[s], TURBOT_CAN_CONFIG_SETPOINT_SEG1_LENGTH, buf, group);
      }
      turbot_can_config_setpoint_ins_t m{};
      m.q_ins_mm = turbot_can_config_setpoint_ins_q_ins_mm_encode(q_ins);
      m.period_ms = turbot_can_config_setpoint_ins_period_ms_encode(4.0f);
      turbot_can_config_setpoint_ins_pack(buf, &m, 8);
      b.inject(TURBOT_CAN_CONFIG_SETPOINT_INS_FRAME_ID, TURBOT_CAN_CONFIG_SETPOINT_INS_LENGTH, buf,
               group);
      ++group;
    }
    b.clock.advance_us(1000);
    b.hal.sample();
    if (timing) {
      const auto t0 = std::chrono::steady_clock::now();
      measured_tick(b.unit);
      const auto t1 = std::chrono::steady_clock::now();
      ns.push_back(static_cast<uint32_t>(
          std::chrono::duration_cast<std::chrono::nanoseconds>(t1 - t0).count()));
    } else {
      measured_tick(b.unit);
    }
    b.hal.apply();
    b.plant.step(1e-3f);
    b.drain();
  }
  const int state = static_cast<int>(b.unit.state());
  std::printf("ticks %d\n", ticks);
  std::printf("state %d\n", state);
  std::printf("refused %u\n", b.unit.rx_stats().refused);
  std::printf("first_fault %u\n", b.unit.faults().first_code());
  if (timing && !ns.empty()) {
    std::sort(ns.begin(), ns.end());
    std::printf("tick_ns_median %u\n", ns[ns.size() / 2]);
    std::printf("tick_ns_p99 %u\n", ns[ns.size() * 99 / 100]);
    std::printf("tick_ns_max %u\n", ns.back());
  }
  std::printf("unit_bytes %zu\n", sizeof(turbot::core::Unit));
  return state == static_cast<int>(turbot::core::NodeState::kEnabled) ? 0 : 4;
}
