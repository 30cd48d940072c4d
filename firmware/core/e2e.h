// End-to-end protection of command frames (after AUTOSAR E2E profile 1):
// byte 0 = CRC-8/SAE-J1850 (poly 0x1D, init 0xFF, xor-out 0xFF) over the
// 11-bit identifier as two little-endian bytes, then bytes 1..dlc-1; byte 1 =
// an 8-bit alive counter. Including the identifier makes a frame that reached
// the wrong node or the wrong message fail its CRC (the E2E "data id").
#pragma once

#include <cstddef>
#include <cstdint>

#include "hal/hal.h"

namespace turbot::e2e {

// Raw CRC-8/SAE-J1850 of a byte string (check value of "123456789" is 0x4B).
uint8_t crc8(const uint8_t* data, size_t len);

// CRC of a command frame as defined above; data[0] is not covered.
uint8_t frame_crc(uint32_t id, const uint8_t* data, uint8_t dlc);

// Write counter into byte 1 and the CRC into byte 0 of a packed frame.
void protect(hal::CanFrame& frame, uint8_t counter);

// How a received command frame fared. Distinct so that lost, stale,
// duplicated and corrupted commands are told apart and counted.
enum class Status : uint8_t {
  kOk = 0,
  kBadLength,  // DLC differs from the message's DBC length
  kBadCrc,     // payload or identifier corrupted
  kDuplicate,  // same counter as the last accepted frame
  kStale,      // counter behind the last accepted one (an old frame)
  kJump,       // counter too far ahead to be loss: refused, stream resynced
};

// Alive-counter supervision for one command stream.
struct CounterState {
  bool synced = false;  // false until the first frame (or after resync())
  uint8_t last = 0;     // counter of the last accepted frame
  uint32_t lost = 0;    // frames inferred lost from counter gaps
  void resync() { synced = false; }
};

// Largest forward gap accepted as frame loss (at 250 Hz: 60 ms of silence,
// beyond which the setpoint watchdog owns the situation anyway).
inline constexpr uint8_t kMaxCounterGap = 15;

// Length and CRC only (no counter): for frames whose counter is judged as
// part of a group, like the configuration setpoint frames.
Status check_integrity(const hal::CanFrame& frame, uint8_t expected_dlc);

// Judge a counter against the stream state; updates state on acceptance
// (and on kJump, so the next consecutive frame is accepted).
Status check_counter(uint8_t counter, CounterState& state);

// Both of the above; on kOk the counter was accepted.
Status check(const hal::CanFrame& frame, uint8_t expected_dlc, CounterState& state);

}  // namespace turbot::e2e
