// E2E protection: CRC check value, counter supervision, refusal codes.
#include <cstring>

#include "check.h"
#include "core/e2e.h"

using turbot::e2e::Status;

static turbot::hal::CanFrame make(uint32_t id, uint8_t dlc, uint8_t counter) {
  turbot::hal::CanFrame f;
  f.id = id;
  f.dlc = dlc;
  for (uint8_t i = 2; i < dlc; ++i) f.data[i] = static_cast<uint8_t>(0x10U + i);
  turbot::e2e::protect(f, counter);
  return f;
}

int main() {
  // Catalogue check value of CRC-8/SAE-J1850.
  const char* nine = "123456789";
  CHECK_EQ(turbot::e2e::crc8(reinterpret_cast<const uint8_t*>(nine), 9), 0x4B);

  // A protected frame passes; each corruption fails with its own code.
  turbot::e2e::CounterState st;
  auto f = make(0x0C1, 8, 7);
  CHECK(turbot::e2e::check(f, 8, st) == Status::kOk);
  auto bad = make(0x0C1, 8, 8);
  bad.data[5] ^= 0x01;
  CHECK(turbot::e2e::check(bad, 8, st) == Status::kBadCrc);
  CHECK_EQ(st.last, 7);  // a refused frame changes nothing
  auto wrong_id = make(0x0C1, 8, 8);
  wrong_id.id = 0x101;  // same bytes on another message: the data id catches it
  CHECK(turbot::e2e::check(wrong_id, 8, st) == Status::kBadCrc);
  auto short_frame = make(0x0C1, 7, 8);
  CHECK(turbot::e2e::check(short_frame, 8, st) == Status::kBadLength);
  auto empty = make(0x0C1, 0, 8);
  CHECK(turbot::e2e::check(empty, 0, st) == Status::kBadLength);

  // Counter: duplicate, stale, loss, jump.
  CHECK(turbot::e2e::check(make(0x0C1, 8, 7), 8, st) == Status::kDuplicate);
  CHECK(turbot::e2e::check(make(0x0C1, 8, 6), 8, st) == Status::kStale);
  CHECK(turbot::e2e::check(make(0x0C1, 8, 8), 8, st) == Status::kOk);
  CHECK_EQ(st.lost, 0U);
  CHECK(turbot::e2e::check(make(0x0C1, 8, 11), 8, st) == Status::kOk);
  CHECK_EQ(st.lost, 2U);
  // Wrap-around 255 -> 0 is consecutive.
  turbot::e2e::CounterState wrap;
  CHECK(turbot::e2e::check(make(0x0C1, 8, 255), 8, wrap) == Status::kOk);
  CHECK(turbot::e2e::check(make(0x0C1, 8, 0), 8, wrap) == Status::kOk);
  CHECK_EQ(wrap.lost, 0U);
  // A jump beyond the loss window is refused, and the stream resyncs on it.
  CHECK(turbot::e2e::check(make(0x0C1, 8, 100), 8, wrap) == Status::kJump);
  CHECK(turbot::e2e::check(make(0x0C1, 8, 101), 8, wrap) == Status::kOk);
  return check::finish("test_core_e2e");
}
