// The byte format fuzz_frames reads (also written by make_corpus, so the seed
// corpus and the harness cannot drift apart).
//
//   byte 0        start state: value % 3 -> 0 fresh PREOP, 1 READY (homed at
//                 start-up with the real HOMING_COMMAND), 2 ENABLED (homed,
//                 START accepted, host heartbeat running)
//   then records, each an op byte followed by its operands (missing trailing
//   bytes read as 0):
//     op % 4 == 0  raw frame:       id_lo id_hi (id & 0x7FF), dlc, 8 data bytes
//     op % 4 == 1  protected frame: fn (id = (fn & 0x1F) << 6 | node 1), dlc,
//                  8 data bytes; the harness writes a valid E2E CRC over it
//                  with counter = data[1] (e2e::protect), so the fuzzer gets
//                  past the CRC and reaches the command handlers
//     op % 4 == 2  ticks: 1 + (op >> 2) ticks of 1 ms (1..64)
//     op % 4 == 3  bus event: (op >> 2) % 6 as hal::CanEvent
//   The dlc byte is taken & 0x0F: 0..15 as a CAN controller's DLC field can
//   carry it; 9..15 are invalid for classic CAN and must be refused by the
//   core (hal::CanFrame holds 8 data bytes whatever the dlc says).
#pragma once

#include <cstdint>

namespace fuzz {

enum Op : uint8_t { kRawFrame = 0, kProtectedFrame = 1, kTicks = 2, kBusEvent = 3 };
enum Start : uint8_t { kFresh = 0, kReady = 1, kEnabled = 2, kStartCount = 3 };
inline constexpr int kMaxTicksPerInput = 4000;  // bounds one execution (~4 s of unit time)

}  // namespace fuzz
