// Test rig for the Unit on the SIL plant: frames in through QueueCan, frames
// out decoded, a recording motor stage so the order of HAL calls within a
// tick is visible. Host-only (uses the plant), shared by the test_unit_*.cpp.
#pragma once

#include <cmath>
#include <cstdio>
#include <cstring>

#include "check.h"
#include "core/codes.h"
#include "core/e2e.h"
#include "core/param_store.h"
#include "core/unit.h"
#include "sim/plant.h"
#include "sim/sim_hal.h"
#include "turbot_can.h"

namespace rig {

using turbot::core::NodeState;
using turbot::hal::CanFrame;
namespace code = turbot::core::code;

// Motors in front of the plant that log every call with the tick it was made in.
class RecordingMotors : public turbot::hal::Motors {
 public:
  struct Call {
    uint64_t tick;
    bool is_enable;
    int joint;
    float value;  // duty, or 1/0 for enable
  };
  explicit RecordingMotors(turbot::sim::PlantHal& inner) : inner_(inner) {}
  void set_duty(int joint, float duty) override {
    log(Call{tick, false, joint, duty});
    inner_.set_duty(joint, duty);
  }
  void enable(bool on) override {
    log(Call{tick, true, -1, on ? 1.0f : 0.0f});
    inner_.enable(on);
  }
  void clear() { n = 0; }
  // First call logged in the given tick (nullptr if none).
  const Call* first_in(uint64_t t) const {
    for (int i = 0; i < n; ++i) {
      if (calls[i].tick == t) return &calls[i];
    }
    return nullptr;
  }
  uint64_t tick = 0;
  static constexpr int kMax = 4096;
  Call calls[kMax];
  int n = 0;

 private:
  void log(const Call& c) {
    if (n < kMax) calls[n++] = c;
  }
  turbot::sim::PlantHal& inner_;
};

struct Result {
  uint8_t command_id, counter, result, detail, state;
};

// The plant's default power-up for unit tests: the insertion stage 5 mm out of
// the sheath (seed Fig. 5.7 case I), so every segment may bend; tests of the
// sheath rule place it themselves.
inline turbot::sim::PlantOptions outside_sheath() {
  turbot::sim::PlantOptions o;
  o.initial_backbone_mm[9] = 5.0f;
  return o;
}

class Rig {
 public:
  explicit Rig(const turbot::sim::PlantOptions& opt = outside_sheath(), bool init_unit = true)
      : plant(opt),
        plant_hal(plant),
        motors(plant_hal),
        nvm(turbot::core::ParamStore::kRequiredBytes) {
    if (init_unit) CHECK(init());
  }

  bool init() {
    turbot::hal::Hal hal;
    hal.can = &can;
    hal.clock = &clock;
    hal.motors = &motors;
    hal.encoders = &plant_hal;
    hal.adc = &plant_hal;
    hal.nvm = &nvm;
    return unit.init(hal, 1);
  }

  // One lockstep tick: clock, unit, plant. Sent frames are collected.
  void step(int n = 1) {
    for (int i = 0; i < n; ++i) {
      clock.advance_us(1000);
      motors.tick = unit.ticks() + 1;
      unit.tick();
      plant.step(1e-3f);
      drain();
      if (heartbeat_period > 0 && unit.ticks() % heartbeat_period == 0) heartbeat();
    }
  }

  void drain() {
    CanFrame f;
    while (can.take_sent(f)) {
      if (sent_n < kMaxSent) sent[sent_n++] = f;
      if (f.id == TURBOT_CAN_COMMAND_RESULT_FRAME_ID && results_n < kMaxResults) {
        turbot_can_command_result_t m{};
        turbot_can_command_result_unpack(&m, f.data, f.dlc);
        results[results_n++] = Result{m.command_id, m.counter, m.result, m.detail, m.state};
      }
    }
  }

  void clear_sent() {
    sent_n = 0;
    results_n = 0;
  }

  // Count of sent frames with this DBC id.
  int count_sent(uint32_t dbc_id) const {
    int c = 0;
    for (int i = 0; i < sent_n; ++i) c += sent[i].id == dbc_id ? 1 : 0;
    return c;
  }
  const CanFrame* last_sent(uint32_t dbc_id) const {
    for (int i = sent_n - 1; i >= 0; --i) {
      if (sent[i].id == dbc_id) return &sent[i];
    }
    return nullptr;
  }

  // Protect and inject a packed frame; counter < 0 takes the next one of
  // this message.
  CanFrame make(uint32_t dbc_id, uint8_t len, const uint8_t* payload, int counter = -1) {
    CanFrame f;
    f.id = dbc_id;
    f.dlc = len;
    std::memcpy(f.data, payload, 8);
    const int fn = static_cast<int>(dbc_id >> 6);
    const uint8_t c = counter >= 0 ? static_cast<uint8_t>(counter) : next_counter[fn]++;
    turbot::e2e::protect(f, c);
    return f;
  }
  void inject(const CanFrame& f) { CHECK(can.inject(f)); }

  CanFrame node_control(uint8_t command, int counter = -1) {
    turbot_can_node_control_t m{};
    m.command = command;
    uint8_t buf[8] = {};
    turbot_can_node_control_pack(buf, &m, sizeof(buf));
    return make(TURBOT_CAN_NODE_CONTROL_FRAME_ID, TURBOT_CAN_NODE_CONTROL_LENGTH, buf, counter);
  }
  CanFrame jog(uint8_t joint, float target_mm, float speed_mm_s = 0.0f, int counter = -1) {
    turbot_can_joint_setpoint_t m{};
    m.joint_index = joint;
    m.target_mm = turbot_can_joint_setpoint_target_mm_encode(target_mm);
    m.speed_limit_mm_s = turbot_can_joint_setpoint_speed_limit_mm_s_encode(speed_mm_s);
    uint8_t buf[8] = {};
    turbot_can_joint_setpoint_pack(buf, &m, sizeof(buf));
    return make(TURBOT_CAN_JOINT_SETPOINT_FRAME_ID, TURBOT_CAN_JOINT_SETPOINT_LENGTH, buf, counter);
  }
  CanFrame homing(uint16_t mask, bool target_valid = false, float target_mm = 0.0f) {
    turbot_can_homing_command_t m{};
    m.joint_mask = mask;
    m.insertion_target_valid = target_valid ? 1 : 0;
    m.insertion_target_mm = turbot_can_homing_command_insertion_target_mm_encode(target_mm);
    uint8_t buf[8] = {};
    turbot_can_homing_command_pack(buf, &m, sizeof(buf));
    return make(TURBOT_CAN_HOMING_COMMAND_FRAME_ID, TURBOT_CAN_HOMING_COMMAND_LENGTH, buf);
  }
  CanFrame param(uint8_t op, uint16_t id, float value) {
    turbot_can_param_request_t m{};
    m.op = op;
    m.param_id = id;
    m.value = value;
    uint8_t buf[8] = {};
    turbot_can_param_request_pack(buf, &m, sizeof(buf));
    return make(TURBOT_CAN_PARAM_REQUEST_FRAME_ID, TURBOT_CAN_PARAM_REQUEST_LENGTH, buf);
  }
  void heartbeat() {
    turbot_can_host_heartbeat_t m{};
    m.host_state = 1;
    m.session_id = session;
    uint8_t buf[8] = {};
    turbot_can_host_heartbeat_pack(buf, &m, sizeof(buf));
    inject(make(TURBOT_CAN_HOST_HEARTBEAT_FRAME_ID, TURBOT_CAN_HOST_HEARTBEAT_LENGTH, buf));
  }
  // The four frames of a configuration group; seg_raw_theta overrides the raw
  // theta of segment seg_raw (for out-of-range tests).
  struct Group {
    CanFrame seg[3];
    CanFrame ins;
  };
  Group group(const float theta[3], const float delta[3], float q_ins_mm, float period_ms = 4.0f,
              int counter = -1) {
    Group g;
    const uint8_t c = counter >= 0 ? static_cast<uint8_t>(counter) : group_counter++;
    const uint32_t ids[3] = {TURBOT_CAN_CONFIG_SETPOINT_SEG1_FRAME_ID,
                             TURBOT_CAN_CONFIG_SETPOINT_SEG2_FRAME_ID,
                             TURBOT_CAN_CONFIG_SETPOINT_SEG3_FRAME_ID};
    for (int s = 0; s < 3; ++s) {
      turbot_can_config_setpoint_seg1_t m{};  // the three segment frames share one layout
      m.theta_rad = turbot_can_config_setpoint_seg1_theta_rad_encode(theta[s]);
      m.delta_rad = turbot_can_config_setpoint_seg1_delta_rad_encode(delta[s]);
      uint8_t buf[8] = {};
      turbot_can_config_setpoint_seg1_pack(buf, &m, sizeof(buf));
      g.seg[s] = make(ids[s], TURBOT_CAN_CONFIG_SETPOINT_SEG1_LENGTH, buf, c);
    }
    turbot_can_config_setpoint_ins_t m{};
    m.q_ins_mm = turbot_can_config_setpoint_ins_q_ins_mm_encode(q_ins_mm);
    m.period_ms = turbot_can_config_setpoint_ins_period_ms_encode(period_ms);
    uint8_t buf[8] = {};
    turbot_can_config_setpoint_ins_pack(buf, &m, sizeof(buf));
    g.ins = make(TURBOT_CAN_CONFIG_SETPOINT_INS_FRAME_ID, TURBOT_CAN_CONFIG_SETPOINT_INS_LENGTH,
                 buf, c);
    return g;
  }
  void send_group(const Group& g) {
    for (const CanFrame& f : g.seg) inject(f);
    inject(g.ins);
  }
  void send_straight(float q_ins_mm = 1.0f) {
    const float th[3] = {kStraight, kStraight, kStraight};
    const float de[3] = {0, 0, 0};
    send_group(group(th, de, q_ins_mm));
  }

  // Home every joint and wait for READY.
  bool home() {
    inject(homing(0x3FF));
    for (int i = 0; i < 8000 && (i < 2 || unit.state() == NodeState::kHoming); ++i) step();
    return unit.state() == NodeState::kReady;
  }
  // READY -> ENABLED with the host heartbeat running.
  bool start() {
    heartbeat_period = 100;
    heartbeat();
    inject(node_control(TURBOT_CAN_NODE_CONTROL_COMMAND_START_CHOICE));
    step(2);
    return unit.state() == NodeState::kEnabled;
  }

  const Result* last_result() const { return results_n > 0 ? &results[results_n - 1] : nullptr; }

  static constexpr float kStraight = 1.57079637f;

  turbot::sim::Plant plant;
  turbot::sim::PlantHal plant_hal;
  RecordingMotors motors;
  turbot::sim::QueueCan can;
  turbot::sim::ManualClock clock;
  turbot::sim::RamNvm nvm;
  turbot::core::Unit unit;
  uint8_t next_counter[32] = {};
  uint8_t group_counter = 0;
  uint16_t session = 7;
  uint64_t heartbeat_period = 0;

  static constexpr int kMaxSent = 20000;
  CanFrame sent[kMaxSent];
  int sent_n = 0;
  static constexpr int kMaxResults = 512;
  Result results[kMaxResults];
  int results_n = 0;
};

}  // namespace rig
