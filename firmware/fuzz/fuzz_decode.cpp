// libFuzzer harness: every generated turbot_can_*_unpack on arbitrary bytes
// and sizes (the codec the core runs on each received frame). Byte 0 picks
// the message, the rest is the payload with its own length (0..n, so short,
// exact and long buffers all occur). Unpack must not read past size, and a
// packed-then-unpacked frame of the DBC length must round-trip bit-exactly
// for the command frames the core parses (the codec's integer API is lossless).
#include <cstddef>
#include <cstdint>
#include <cstring>

#include "turbot_can.h"

namespace {

// Unpack from an exactly sized heap copy so ASan sees any read past size.
template <typename Msg, typename Unpack, typename Pack>
void roundtrip(const uint8_t* src, size_t n, size_t dbc_len, Unpack unpack, Pack pack) {
  uint8_t* buf = new uint8_t[n > 0 ? n : 1];
  if (n > 0) std::memcpy(buf, src, n);
  Msg m{};
  const int rc = unpack(&m, buf, n);
  if (n >= dbc_len) {
    if (rc != 0) __builtin_trap();  // a long-enough buffer always decodes
    uint8_t out[8] = {};
    if (pack(out, &m, sizeof out) != static_cast<int>(dbc_len)) __builtin_trap();
    Msg again{};
    if (unpack(&again, out, dbc_len) != 0) __builtin_trap();
    if (std::memcmp(&m, &again, sizeof m) != 0) __builtin_trap();
  }
  delete[] buf;
}

#define TURBOT_FUZZ_MSG(name, NAME)                                        \
  roundtrip<turbot_can_##name##_t>(payload, n, TURBOT_CAN_##NAME##_LENGTH, \
                                   turbot_can_##name##_unpack, turbot_can_##name##_pack)

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  const uint8_t* payload = data + 1;
  const size_t n = size - 1;
  switch (data[0] % 18) {
    case 0:
      TURBOT_FUZZ_MSG(estop, ESTOP);
      break;
    case 1:
      TURBOT_FUZZ_MSG(fault_report, FAULT_REPORT);
      break;
    case 2:
      TURBOT_FUZZ_MSG(node_control, NODE_CONTROL);
      break;
    case 3:
      TURBOT_FUZZ_MSG(config_setpoint_seg1, CONFIG_SETPOINT_SEG1);
      break;
    case 4:
      TURBOT_FUZZ_MSG(config_setpoint_seg2, CONFIG_SETPOINT_SEG2);
      break;
    case 5:
      TURBOT_FUZZ_MSG(config_setpoint_seg3, CONFIG_SETPOINT_SEG3);
      break;
    case 6:
      TURBOT_FUZZ_MSG(config_setpoint_ins, CONFIG_SETPOINT_INS);
      break;
    case 7:
      TURBOT_FUZZ_MSG(joint_setpoint, JOINT_SETPOINT);
      break;
    case 8:
      TURBOT_FUZZ_MSG(homing_command, HOMING_COMMAND);
      break;
    case 9:
      TURBOT_FUZZ_MSG(param_request, PARAM_REQUEST);
      break;
    case 10:
      TURBOT_FUZZ_MSG(param_response, PARAM_RESPONSE);
      break;
    case 11:
      TURBOT_FUZZ_MSG(joint_status, JOINT_STATUS);
      break;
    case 12:
      TURBOT_FUZZ_MSG(config_status, CONFIG_STATUS);
      break;
    case 13:
      TURBOT_FUZZ_MSG(homing_status, HOMING_STATUS);
      break;
    case 14:
      TURBOT_FUZZ_MSG(unit_diag, UNIT_DIAG);
      break;
    case 15:
      TURBOT_FUZZ_MSG(host_heartbeat, HOST_HEARTBEAT);
      break;
    case 16:
      TURBOT_FUZZ_MSG(unit_heartbeat, UNIT_HEARTBEAT);
      break;
    case 17:
      TURBOT_FUZZ_MSG(command_result, COMMAND_RESULT);
      break;
  }
  return 0;
}
