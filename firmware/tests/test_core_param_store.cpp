// Parameter store and parameter access (core only: a static flash image in the
// test stands in for the NVM; the power-cut sweep over RamNvm is in
// test_sim_param_store.cpp).
#include <cmath>
#include <cstring>

#include "array_nvm.h"
#include "check.h"
#include "core/codes.h"
#include "core/param_store.h"
#include "core/params_access.h"

using turbot::core::LoadResult;
using turbot::core::ParamStore;
namespace params = turbot::params;
namespace code = turbot::core::code;

namespace {

using test_nvm::ArrayNvm;

class SmallNvm : public ArrayNvm {
 public:
  size_t size() const override { return ParamStore::kRequiredBytes - 1; }
};

float values[params::kCount];
float loaded[params::kCount];
float defaults[params::kCount];

bool equal(const float (&a)[params::kCount], const float (&b)[params::kCount]) {
  return std::memcmp(a, b, sizeof a) == 0;
}

// A distinct valid set: every parameter moved inside its range.
void make_set(float (&v)[params::kCount], float frac) {
  for (int i = 0; i < params::kCount; ++i) {
    const auto& t = params::kTable[i];
    v[i] = t.min + frac * (t.max - t.min);
    if (i >= params::kBacklashMode && i < params::kBacklashMode + 10) v[i] = std::nearbyint(v[i]);
  }
}

uint32_t rd32(const uint8_t* p) {
  return static_cast<uint32_t>(p[0]) | (static_cast<uint32_t>(p[1]) << 8) |
         (static_cast<uint32_t>(p[2]) << 16) | (static_cast<uint32_t>(p[3]) << 24);
}
void wr32(uint8_t* p, uint32_t v) {
  for (int i = 0; i < 4; ++i) p[i] = static_cast<uint8_t>(v >> (8 * i));
}
// Rewrite a slot's CRC after a deliberate edit, so only the edited field is wrong.
void fix_crc(ArrayNvm& nvm, int slot) {
  uint8_t* base = nvm.mem + slot * ParamStore::kSlotStride;
  const size_t n = ParamStore::kCrcEndBytes - 4;
  wr32(base + n, turbot::core::crc32(base, n));
}

void test_crc32() {
  const char* nine = "123456789";
  CHECK_EQ(turbot::core::crc32(nine, 9), 0xCBF43926u);  // catalogue check value
  CHECK_EQ(turbot::core::crc32(nine, 0), 0u);
  // Chaining equals one pass.
  CHECK_EQ(turbot::core::crc32(nine + 4, 5, turbot::core::crc32(nine, 4)), 0xCBF43926u);
}

void test_params_access() {
  turbot::core::load_defaults(defaults);
  for (int i = 0; i < params::kCount; ++i) {
    CHECK_EQ(turbot::core::check_param(i, defaults[i]), code::kOk);
  }
  CHECK(turbot::core::check_all(defaults));
  const int kp = params::kPidKp;
  CHECK_NEAR(defaults[kp], params::kTable[kp].default_value, 0.0);
  CHECK_EQ(turbot::core::check_param(kp, params::kTable[kp].max), code::kOk);
  CHECK_EQ(turbot::core::check_param(kp, params::kTable[kp].min), code::kOk);
  CHECK_EQ(turbot::core::check_param(kp, std::nextafter(params::kTable[kp].max, 1e30f)),
           code::kOutOfRange);
  CHECK_EQ(turbot::core::check_param(kp, std::nextafter(params::kTable[kp].min, -1e30f)),
           code::kOutOfRange);
  CHECK_EQ(turbot::core::check_param(kp, NAN), code::kOutOfRange);
  CHECK_EQ(turbot::core::check_param(kp, INFINITY), code::kOutOfRange);
  CHECK_EQ(turbot::core::check_param(kp, -INFINITY), code::kOutOfRange);
  CHECK_EQ(turbot::core::check_param(-1, 0.0f), code::kParamUnknown);
  CHECK_EQ(turbot::core::check_param(params::kCount, 0.0f), code::kParamUnknown);
  // backlash_mode is an enumeration: 0, 1, 2 only.
  const int bm = params::kBacklashMode + 3;
  CHECK_EQ(turbot::core::check_param(bm, 2.0f), code::kOk);
  CHECK_EQ(turbot::core::check_param(bm, 1.5f), code::kOutOfRange);
  CHECK_EQ(turbot::core::check_param(bm, 3.0f), code::kOutOfRange);
  // The kappa grid accepts its default (kappa = r) and refuses 0.
  CHECK_EQ(turbot::core::check_param(params::kKappa + 17, 1.725f), code::kOk);
  CHECK_EQ(turbot::core::check_param(params::kKappa + 17, 0.0f), code::kOutOfRange);
  float bad[params::kCount];
  std::memcpy(bad, defaults, sizeof bad);
  bad[params::kKappa + 400] = NAN;
  CHECK(!turbot::core::check_all(bad));
}

void test_virgin_and_round_trip() {
  static ArrayNvm nvm;
  ParamStore store;
  store.bind(nvm);
  std::memset(loaded, 0, sizeof loaded);
  CHECK(store.load(loaded) == LoadResult::kDefaultsEmpty);
  CHECK(equal(loaded, defaults));
  CHECK_EQ(store.sequence(), 0u);

  make_set(values, 0.25f);
  CHECK(store.save(values));
  CHECK_EQ(store.sequence(), 1u);
  CHECK(store.load(loaded) == LoadResult::kSlotA);
  CHECK(equal(loaded, values));

  // Saves alternate between the slots, each newer than the last.
  make_set(values, 0.5f);
  CHECK(store.save(values));
  CHECK_EQ(store.sequence(), 2u);
  CHECK(store.load(loaded) == LoadResult::kSlotB);
  CHECK(equal(loaded, values));
  make_set(values, 0.75f);
  CHECK(store.save(values));
  CHECK(store.load(loaded) == LoadResult::kSlotA);
  CHECK_EQ(store.sequence(), 3u);
  CHECK(equal(loaded, values));

  // A fresh store object (a reboot) finds the same set.
  ParamStore again;
  again.bind(nvm);
  std::memset(loaded, 0, sizeof loaded);
  CHECK(again.load(loaded) == LoadResult::kSlotA);
  CHECK(equal(loaded, values));
}

// Two valid slots (A seq 1 = set 0.2, B seq 2 = set 0.4), then one corruption
// of the newer slot B: load must fall back to A, exactly.
void expect_fallback(void (*corrupt)(ArrayNvm&), const char* what) {
  static ArrayNvm nvm;
  std::memset(nvm.mem, 0xFF, sizeof nvm.mem);
  ParamStore store;
  store.bind(nvm);
  float a[params::kCount], b[params::kCount];
  make_set(a, 0.2f);
  make_set(b, 0.4f);
  CHECK(store.save(a));
  CHECK(store.save(b));
  corrupt(nvm);
  std::memset(loaded, 0, sizeof loaded);
  const LoadResult r = store.load(loaded);
  const bool ok = r == LoadResult::kSlotA && equal(loaded, a) && store.sequence() == 1u;
  CHECK(ok);
  if (!ok) std::printf("    fallback failed for: %s\n", what);
  CHECK(!store.slot_valid(1));
  // The next save goes to the invalid slot, never over the good one.
  CHECK(store.save(b));
  CHECK(store.load(loaded) == LoadResult::kSlotB);
  CHECK(equal(loaded, b));
  CHECK_EQ(store.sequence(), 2u);
}

uint8_t* slot_b(ArrayNvm& n) { return n.mem + ParamStore::kSlotStride; }

void test_corruptions() {
  expect_fallback([](ArrayNvm& n) { slot_b(n)[100] ^= 0x04; }, "flipped value bit (CRC)");
  expect_fallback([](ArrayNvm& n) { slot_b(n)[ParamStore::kCrcEndBytes - 1] ^= 0x80; }, "CRC byte");
  expect_fallback(
      [](ArrayNvm& n) {
        wr32(slot_b(n) + 4, rd32(slot_b(n) + 4) + 1);  // version 2, CRC made consistent
        fix_crc(n, 1);
      },
      "wrong version");
  expect_fallback(
      [](ArrayNvm& n) {
        slot_b(n)[6] = static_cast<uint8_t>(slot_b(n)[6] - 1);  // count - 1
        fix_crc(n, 1);
      },
      "wrong count");
  expect_fallback(
      [](ArrayNvm& n) {
        // PID kp of joint 0 beyond its max, CRC consistent: range check catches it.
        float f = params::kTable[params::kPidKp].max * 2.0f;
        std::memcpy(slot_b(n) + ParamStore::kHeaderBytes + 4 * params::kPidKp, &f, 4);
        fix_crc(n, 1);
      },
      "out-of-range value");
  expect_fallback(
      [](ArrayNvm& n) {
        const float f = NAN;
        std::memcpy(slot_b(n) + ParamStore::kHeaderBytes + 4 * params::kKappa, &f, 4);
        fix_crc(n, 1);
      },
      "NaN value");
  expect_fallback([](ArrayNvm& n) { slot_b(n)[0] = 0x00; }, "magic");
}

void test_both_bad_and_misc() {
  static ArrayNvm nvm;
  ParamStore store;
  store.bind(nvm);
  make_set(values, 0.3f);
  CHECK(store.save(values));
  nvm.mem[50] ^= 0x01;  // the only slot is corrupt now
  std::memset(loaded, 0, sizeof loaded);
  CHECK(store.load(loaded) == LoadResult::kDefaults);  // corrupt, not virgin
  CHECK(equal(loaded, defaults));
  CHECK_EQ(store.sequence(), 0u);

  // An invalid set is refused and the store is untouched.
  std::memset(nvm.mem, 0xFF, sizeof nvm.mem);
  CHECK(store.save(values));
  uint8_t before[ArrayNvm::kBytes];
  std::memcpy(before, nvm.mem, sizeof before);
  float bad[params::kCount];
  std::memcpy(bad, values, sizeof bad);
  bad[params::kMaxSpeedMmS] = 1e6f;
  CHECK(!store.save(bad));
  CHECK(std::memcmp(before, nvm.mem, sizeof before) == 0);

  // A failing device: save reports false, the previous set survives.
  nvm.fail_writes = true;
  make_set(values, 0.6f);
  CHECK(!store.save(values));
  nvm.fail_writes = false;
  make_set(values, 0.3f);
  CHECK(store.load(loaded) == LoadResult::kSlotA);
  CHECK(equal(loaded, values));

  // Unbound or too small: defaults, and no save.
  ParamStore unbound;
  CHECK(unbound.load(loaded) == LoadResult::kDefaults);
  CHECK(equal(loaded, defaults));
  CHECK(!unbound.save(values));
  static SmallNvm small;
  ParamStore tiny;
  tiny.bind(small);
  CHECK(tiny.load(loaded) == LoadResult::kDefaults);
  CHECK(!tiny.save(values));
}

void test_sequence_wrap() {
  // Slots with sequences 0xFFFFFFFF (A) and 0 (B): B is newer modulo 2^32.
  static ArrayNvm nvm;
  ParamStore store;
  store.bind(nvm);
  float a[params::kCount], b[params::kCount];
  make_set(a, 0.1f);
  make_set(b, 0.9f);
  CHECK(store.save(a));  // slot A, seq 1
  CHECK(store.save(b));  // slot B, seq 2
  wr32(nvm.mem + 8, 0xFFFFFFFFu);
  fix_crc(nvm, 0);
  wr32(slot_b(nvm) + 8, 0u);
  fix_crc(nvm, 1);
  CHECK(store.load(loaded) == LoadResult::kSlotB);
  CHECK(equal(loaded, b));
  CHECK_EQ(store.sequence(), 0u);
  // The next save overwrites A (the older) with sequence 1.
  CHECK(store.save(a));
  CHECK(store.load(loaded) == LoadResult::kSlotA);
  CHECK_EQ(store.sequence(), 1u);
  CHECK(equal(loaded, a));
}

}  // namespace

int main() {
  test_crc32();
  test_params_access();
  test_virgin_and_round_trip();
  test_corruptions();
  test_both_bad_and_misc();
  test_sequence_wrap();
  return check::finish("test_core_param_store");
}
