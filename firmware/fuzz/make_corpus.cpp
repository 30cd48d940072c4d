// Writes the seed corpora of the three fuzzers (committed under
// firmware/fuzz/corpus/<fuzzer>/; regenerate with firmware/fuzz/run.sh
// --corpus). Usage: make_corpus FRAMES_TXT OUT_DIR
//   fuzz_frames/      the command frames of tests/vectors/frames.txt as raw
//                     frames (their CRCs are valid for node 1) on each start
//                     state, plus a homing run, START + jog, and a straight
//                     configuration group on the ENABLED unit
//   fuzz_param_store/ a virgin store, a store saved once with the defaults
//                     (slot A), and one saved twice (A and B, B newer)
//   fuzz_decode/      every frame of frames.txt for its message
// Linked with libFuzzer's no-main runtime (the instrumented core needs its
// coverage callbacks); it has its own main, so no fuzzing happens here.
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "core/param_store.h"
#include "core/params_access.h"
#include "frames_input.h"
#include "sim/sim_hal.h"
#include "turbot_can.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t*, size_t) { return 0; }

namespace {

using Bytes = std::vector<uint8_t>;
using turbot::core::ParamStore;

struct Line {
  std::string name;
  uint32_t id;
  uint8_t dlc;
  uint8_t data[8];
};

const char* const kMessages[18] = {"ESTOP",
                                   "FAULT_REPORT",
                                   "NODE_CONTROL",
                                   "CONFIG_SETPOINT_SEG1",
                                   "CONFIG_SETPOINT_SEG2",
                                   "CONFIG_SETPOINT_SEG3",
                                   "CONFIG_SETPOINT_INS",
                                   "JOINT_SETPOINT",
                                   "HOMING_COMMAND",
                                   "PARAM_REQUEST",
                                   "PARAM_RESPONSE",
                                   "JOINT_STATUS",
                                   "CONFIG_STATUS",
                                   "HOMING_STATUS",
                                   "UNIT_DIAG",
                                   "HOST_HEARTBEAT",
                                   "UNIT_HEARTBEAT",
                                   "COMMAND_RESULT"};

std::vector<Line> read_frames(const char* path) {
  std::vector<Line> out;
  FILE* f = std::fopen(path, "r");
  if (f == nullptr) {
    std::perror(path);
    std::exit(1);
  }
  char buf[1024];
  while (std::fgets(buf, sizeof buf, f) != nullptr) {
    if (buf[0] == '#' || buf[0] == '\n') continue;
    char name[64], hex[64];
    unsigned id = 0, dlc = 0;
    if (std::sscanf(buf, "%63s %x %u %63s", name, &id, &dlc, hex) != 4 || dlc > 8) continue;
    Line l{name, id, static_cast<uint8_t>(dlc), {}};
    for (unsigned i = 0; i < dlc; ++i) {
      unsigned b = 0;
      std::sscanf(hex + 2 * i, "%2x", &b);
      l.data[i] = static_cast<uint8_t>(b);
    }
    out.push_back(l);
  }
  std::fclose(f);
  return out;
}

void write(const std::string& dir, const std::string& name, const Bytes& b) {
  const std::string path = dir + "/" + name;
  FILE* f = std::fopen(path.c_str(), "wb");
  if (f == nullptr || std::fwrite(b.data(), 1, b.size(), f) != b.size()) {
    std::perror(path.c_str());
    std::exit(1);
  }
  std::fclose(f);
}

void raw(Bytes& b, uint32_t id, uint8_t dlc, const uint8_t* data) {
  b.push_back(fuzz::kRawFrame);
  b.push_back(static_cast<uint8_t>(id & 0xFF));
  b.push_back(static_cast<uint8_t>(id >> 8));
  b.push_back(dlc);
  for (int i = 0; i < 8; ++i) b.push_back(data[i]);
}
void protected_frame(Bytes& b, uint32_t dbc_id, uint8_t dlc, const uint8_t* data, uint8_t ctr) {
  b.push_back(fuzz::kProtectedFrame);
  b.push_back(static_cast<uint8_t>(dbc_id >> 6));
  b.push_back(dlc);
  b.push_back(0);  // CRC, written by the harness
  b.push_back(ctr);
  for (int i = 2; i < 8; ++i) b.push_back(data[i]);
}
void ticks(Bytes& b, int n) {
  while (n > 0) {
    const int k = n > 64 ? 64 : n;
    b.push_back(static_cast<uint8_t>(fuzz::kTicks | (k - 1) << 2));
    n -= k;
  }
}

void frames_corpus(const std::vector<Line>& lines, const std::string& dir) {
  int i = 0;
  for (const Line& l : lines) {
    if (l.name == "FAULT_REPORT" || l.name.find("STATUS") != std::string::npos ||
        l.name.find("RESPONSE") != std::string::npos || l.name == "UNIT_DIAG" ||
        l.name == "UNIT_HEARTBEAT" || l.name == "COMMAND_RESULT")
      continue;  // the unit's own transmit frames: not inputs
    Bytes b{static_cast<uint8_t>(i % fuzz::kStartCount)};
    raw(b, l.id, l.dlc, l.data);
    ticks(b, 4);
    write(dir, "vector_" + std::to_string(i++), b);
  }
  uint8_t buf[8] = {};
  {  // Homing from PREOP (what the harness does once for its snapshots).
    turbot_can_homing_command_t m{};
    m.joint_mask = 0x3FF;
    turbot_can_homing_command_pack(buf, &m, sizeof buf);
    Bytes b{fuzz::kFresh};
    protected_frame(b, TURBOT_CAN_HOMING_COMMAND_FRAME_ID, TURBOT_CAN_HOMING_COMMAND_LENGTH, buf,
                    0);
    ticks(b, 1000);
    write(dir, "homing", b);
  }
  {  // READY: heartbeat, START, a jog of joint 0.
    Bytes b{fuzz::kReady};
    turbot_can_host_heartbeat_t hb{};
    hb.host_state = 1;
    hb.session_id = 7;
    std::memset(buf, 0, sizeof buf);
    turbot_can_host_heartbeat_pack(buf, &hb, sizeof buf);
    protected_frame(b, TURBOT_CAN_HOST_HEARTBEAT_FRAME_ID, TURBOT_CAN_HOST_HEARTBEAT_LENGTH, buf,
                    40);
    turbot_can_node_control_t nc{};
    nc.command = TURBOT_CAN_NODE_CONTROL_COMMAND_START_CHOICE;
    std::memset(buf, 0, sizeof buf);
    turbot_can_node_control_pack(buf, &nc, sizeof buf);
    protected_frame(b, TURBOT_CAN_NODE_CONTROL_FRAME_ID, TURBOT_CAN_NODE_CONTROL_LENGTH, buf, 40);
    ticks(b, 2);
    turbot_can_joint_setpoint_t js{};
    js.joint_index = 0;
    js.target_mm = turbot_can_joint_setpoint_target_mm_encode(1.0f);
    js.speed_limit_mm_s = turbot_can_joint_setpoint_speed_limit_mm_s_encode(2.0f);
    std::memset(buf, 0, sizeof buf);
    turbot_can_joint_setpoint_pack(buf, &js, sizeof buf);
    protected_frame(b, TURBOT_CAN_JOINT_SETPOINT_FRAME_ID, TURBOT_CAN_JOINT_SETPOINT_LENGTH, buf,
                    0);
    ticks(b, 200);
    write(dir, "start_jog", b);
  }
  {  // ENABLED: one straight configuration group, then an e-stop.
    Bytes b{fuzz::kEnabled};
    const uint32_t ids[3] = {TURBOT_CAN_CONFIG_SETPOINT_SEG1_FRAME_ID,
                             TURBOT_CAN_CONFIG_SETPOINT_SEG2_FRAME_ID,
                             TURBOT_CAN_CONFIG_SETPOINT_SEG3_FRAME_ID};
    for (uint32_t id : ids) {
      turbot_can_config_setpoint_seg1_t m{};
      m.theta_rad = turbot_can_config_setpoint_seg1_theta_rad_encode(1.57079637f);
      std::memset(buf, 0, sizeof buf);
      turbot_can_config_setpoint_seg1_pack(buf, &m, sizeof buf);
      protected_frame(b, id, TURBOT_CAN_CONFIG_SETPOINT_SEG1_LENGTH, buf, 0);
    }
    turbot_can_config_setpoint_ins_t ins{};
    ins.q_ins_mm = turbot_can_config_setpoint_ins_q_ins_mm_encode(1.0f);
    ins.period_ms = turbot_can_config_setpoint_ins_period_ms_encode(4.0f);
    std::memset(buf, 0, sizeof buf);
    turbot_can_config_setpoint_ins_pack(buf, &ins, sizeof buf);
    protected_frame(b, TURBOT_CAN_CONFIG_SETPOINT_INS_FRAME_ID,
                    TURBOT_CAN_CONFIG_SETPOINT_INS_LENGTH, buf, 0);
    ticks(b, 20);
    const uint8_t estop[8] = {};
    raw(b, TURBOT_CAN_ESTOP_FRAME_ID, TURBOT_CAN_ESTOP_LENGTH, estop);
    ticks(b, 5);
    write(dir, "enabled_group_estop", b);
  }
}

Bytes store_input(const turbot::sim::RamNvm& nvm, bool both) {
  Bytes b{0};
  const uint8_t* mem = const_cast<turbot::sim::RamNvm&>(nvm).data();
  b.insert(b.end(), mem, mem + ParamStore::kSlotBytes);
  if (both)
    b.insert(b.end(), mem + ParamStore::kSlotStride,
             mem + ParamStore::kSlotStride + ParamStore::kSlotBytes);
  return b;
}

void store_corpus(const std::string& dir) {
  write(dir, "virgin", Bytes{0});
  turbot::sim::RamNvm nvm(ParamStore::kRequiredBytes);
  ParamStore store;
  store.bind(nvm);
  float values[turbot::params::kCount];
  turbot::core::load_defaults(values);
  if (!store.save(values)) std::exit(1);
  write(dir, "defaults_slot_a", store_input(nvm, false));
  if (!store.save(values)) std::exit(1);
  write(dir, "defaults_both_slots", store_input(nvm, true));
}

void decode_corpus(const std::vector<Line>& lines, const std::string& dir) {
  int i = 0;
  for (const Line& l : lines) {
    for (int m = 0; m < 18; ++m) {
      if (l.name != kMessages[m]) continue;
      Bytes b{static_cast<uint8_t>(m)};
      b.insert(b.end(), l.data, l.data + l.dlc);
      write(dir, "vector_" + std::to_string(i++), b);
    }
  }
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 3) {
    std::fprintf(stderr, "usage: make_corpus FRAMES_TXT OUT_DIR\n");
    return 2;
  }
  const std::vector<Line> lines = read_frames(argv[1]);
  const std::string out = argv[2];
  frames_corpus(lines, out + "/fuzz_frames");
  store_corpus(out + "/fuzz_param_store");
  decode_corpus(lines, out + "/fuzz_decode");
  return 0;
}
