// Read-only identity values (firmware_version, profile_digest,
// param_table_digest; params::kIdentity) through real PARAM_REQUEST frames on
// a Unit with a bare HAL (no plant, no OS): READ answers them, WRITE answers
// PARAM_READ_ONLY with the value in force and changes nothing (parameters,
// the NVM image), SAVE/LOAD/DEFAULTS leave them as compiled in.
#include <cmath>
#include <cstring>

#include "array_nvm.h"
#include "check.h"
#include "core/codes.h"
#include "core/e2e.h"
#include "core/param_store.h"
#include "core/params_access.h"
#include "core/unit.h"
#include "turbot_can.h"
#include "turbot_params.h"

using turbot::core::ParamStore;
using turbot::hal::CanFrame;
namespace params = turbot::params;
namespace code = turbot::core::code;

namespace {

// Frames in through a small queue; the last PARAM_RESPONSE out is kept.
class QueueCan : public turbot::hal::Can {
 public:
  bool send(const CanFrame& f) override {
    if (f.id == TURBOT_CAN_PARAM_RESPONSE_FRAME_ID) {
      last_response = f;
      ++responses;
    }
    return true;
  }
  bool receive(CanFrame& f) override {
    if (head == tail) return false;
    f = rx[head++ % kDepth];
    return true;
  }
  bool inject(const CanFrame& f) {
    if (tail - head >= kDepth) return false;
    rx[tail++ % kDepth] = f;
    return true;
  }
  static constexpr int kDepth = 16;
  CanFrame rx[kDepth];
  int head = 0;
  int tail = 0;
  CanFrame last_response;
  int responses = 0;
};

class StepClock : public turbot::hal::Clock {
 public:
  uint64_t now_us() override { return t_us; }
  uint64_t t_us = 0;
};

class IdleMotors : public turbot::hal::Motors {
 public:
  void set_duty(int, float) override {}
  void enable(bool) override {}
};

// Encoders at rest, pots mid-scale: enough for PREOP, where parameters are answered.
class RestSensors : public turbot::hal::Encoders, public turbot::hal::Adc {
 public:
  int32_t count(int) override { return 0; }
  uint16_t pot_raw(int) override { return 2048; }
};

using test_nvm::ArrayNvm;

// Static: the Unit and the NVM image are too big for a test's stack on the M4.
QueueCan can;
StepClock clock_;
IdleMotors motors;
RestSensors sensors;
ArrayNvm nvm;
turbot::core::Unit unit;
uint8_t nvm_before[ArrayNvm::kBytes];
float params_before[params::kCount];
uint8_t counter = 0;

struct Response {
  bool ok;  // exactly one PARAM_RESPONSE came back
  uint8_t op, result;
  uint16_t id;
  float value;
};

Response request(uint8_t op, uint16_t id, float value) {
  turbot_can_param_request_t m{};
  m.op = op;
  m.param_id = id;
  m.value = value;
  CanFrame f;
  f.id = TURBOT_CAN_PARAM_REQUEST_FRAME_ID;
  f.dlc = TURBOT_CAN_PARAM_REQUEST_LENGTH;
  turbot_can_param_request_pack(f.data, &m, sizeof f.data);
  turbot::e2e::protect(f, counter++);
  const int before = can.responses;
  CHECK(can.inject(f));
  clock_.t_us += 1000;
  unit.tick();
  Response r{};
  r.ok = can.responses == before + 1;
  turbot_can_param_response_t a{};
  turbot_can_param_response_unpack(&a, can.last_response.data, can.last_response.dlc);
  r.op = a.op;
  r.result = a.result;
  r.id = a.param_id;
  r.value = a.value;
  return r;
}

constexpr uint8_t kRead = TURBOT_CAN_PARAM_REQUEST_OP_READ_CHOICE;
constexpr uint8_t kWrite = TURBOT_CAN_PARAM_REQUEST_OP_WRITE_CHOICE;
constexpr uint8_t kSave = TURBOT_CAN_PARAM_REQUEST_OP_SAVE_CHOICE;
constexpr uint8_t kLoad = TURBOT_CAN_PARAM_REQUEST_OP_LOAD_CHOICE;
constexpr uint8_t kDefaults = TURBOT_CAN_PARAM_REQUEST_OP_DEFAULTS_CHOICE;

void snapshot() {
  std::memcpy(nvm_before, nvm.mem, sizeof nvm_before);
  for (int i = 0; i < params::kCount; ++i) params_before[i] = unit.param(i);
}

bool params_unchanged() {
  for (int i = 0; i < params::kCount; ++i) {
    if (unit.param(i) != params_before[i]) return false;
  }
  return true;
}

// Every identity id reads its compiled-in value.
void check_reads() {
  for (int i = 0; i < params::kIdentityCount; ++i) {
    const params::Identity& e = params::kIdentity[i];
    const Response r = request(kRead, e.id, 0.0f);
    CHECK(r.ok);
    CHECK_EQ(r.result, code::kOk);
    CHECK_EQ(r.op, kRead);
    CHECK_EQ(r.id, e.id);
    CHECK(r.value == e.value);
  }
}

}  // namespace

int main() {
  // The table: three entries at least, in their own id range, none a stored
  // parameter, each an integer a float32 holds exactly.
  CHECK(params::kIdentityCount >= 3);
  CHECK(params::kIdentity[0].value == params::kFirmwareVersion);
  for (int i = 0; i < params::kIdentityCount; ++i) {
    const params::Identity& e = params::kIdentity[i];
    CHECK(e.id >= 0x0F0 && e.id <= 0x0FF);
    CHECK_EQ(params::index_of(e.id), -1);
    CHECK_EQ(params::identity_index_of(e.id), i);
    CHECK(e.value >= 0.0f && e.value < 16777216.0f && std::nearbyint(e.value) == e.value);
    float v = -1.0f;
    CHECK(turbot::core::identity_value(e.id, &v));
    CHECK(v == e.value);
  }
  float untouched = -1.0f;
  CHECK(!turbot::core::identity_value(0x0FF, &untouched));  // a free id of the range
  CHECK(untouched == -1.0f);
  CHECK(!turbot::core::identity_value(0x001, &untouched));  // a stored parameter
  CHECK(params::kProfileDigest != params::kParamTableDigest);

  turbot::hal::Hal hal;
  hal.can = &can;
  hal.clock = &clock_;
  hal.motors = &motors;
  hal.encoders = &sensors;
  hal.adc = &sensors;
  hal.nvm = &nvm;
  CHECK(unit.init(hal, 1));
  clock_.t_us += 1000;
  unit.tick();

  check_reads();

  // WRITE: refused, the value in force answered, nothing changed anywhere.
  // A store image is written first so "untouched" means something.
  CHECK_EQ(request(kSave, 0, 0.0f).result, code::kOk);
  const float attempts[] = {0.0f, 1.0f, -1.0f, 16777215.0f, std::nanf("")};
  for (int i = 0; i < params::kIdentityCount; ++i) {
    const params::Identity& e = params::kIdentity[i];
    for (float attempt : attempts) {
      snapshot();
      const int nvm_writes = nvm.writes;
      const uint32_t refused = unit.rx_stats().refused;
      const Response r = request(kWrite, e.id, attempt);
      CHECK(r.ok);
      CHECK_EQ(r.result, code::kParamReadOnly);
      CHECK_EQ(r.op, kWrite);
      CHECK_EQ(r.id, e.id);
      CHECK(r.value == e.value);
      CHECK_EQ(unit.rx_stats().refused, refused + 1);
      CHECK(params_unchanged());
      CHECK_EQ(nvm.writes, nvm_writes);
      CHECK(std::memcmp(nvm.mem, nvm_before, sizeof nvm_before) == 0);
    }
    // Writing the very value in force is no exception: identity is never written.
    const Response same = request(kWrite, e.id, e.value);
    CHECK_EQ(same.result, code::kParamReadOnly);
  }
  check_reads();

  // A free id of the identity range is unknown, not read-only.
  CHECK_EQ(request(kRead, 0x0FF, 0.0f).result, code::kParamUnknown);
  CHECK_EQ(request(kWrite, 0x0FF, 1.0f).result, code::kParamUnknown);

  // SAVE, LOAD and DEFAULTS work as before and leave the identity as compiled in.
  CHECK_EQ(request(kWrite, params::kTable[0].id, params::kTable[0].min).result, code::kOk);
  const uint32_t seq = unit.param_store().sequence();
  const Response saved = request(kSave, 0, 0.0f);
  CHECK_EQ(saved.result, code::kOk);
  CHECK_EQ(unit.param_store().sequence(), seq + 1);
  CHECK_EQ(request(kDefaults, 0, 0.0f).result, code::kOk);
  CHECK(unit.param(0) == params::kTable[0].default_value);
  check_reads();
  CHECK_EQ(request(kLoad, 0, 0.0f).result, code::kOk);
  CHECK(unit.param(0) == params::kTable[0].min);
  check_reads();

  return check::finish("test_core_param_identity");
}
