// Parameter store against power loss: a save cut at EVERY byte offset of its
// erase and program sequence (RamNvm::cut_after). After each cut and a
// "reboot", load must return either the complete old set or the complete new
// set, never a mixture, never garbage. Also the RamNvm and FileNvm backends.
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <vector>

#include "check.h"
#include "core/param_store.h"
#include "core/params_access.h"
#include "sim/sim_hal.h"

using turbot::core::LoadResult;
using turbot::core::ParamStore;
using turbot::sim::RamNvm;
namespace params = turbot::params;

namespace {

float set_old[params::kCount], set_new[params::kCount], got[params::kCount],
    defaults[params::kCount];

void make_set(float (&v)[params::kCount], float frac) {
  for (int i = 0; i < params::kCount; ++i) {
    const auto& t = params::kTable[i];
    v[i] = t.min + frac * (t.max - t.min);
    if (i >= params::kBacklashMode && i < params::kBacklashMode + 10) v[i] = std::nearbyint(v[i]);
  }
}

bool equal(const float (&a)[params::kCount], const float (&b)[params::kCount]) {
  return std::memcmp(a, b, sizeof a) == 0;
}

void test_ram_nvm_semantics() {
  RamNvm nvm(64);
  uint8_t b[4] = {0x0F, 0xF0, 0x00, 0xAA};
  uint8_t r[4];
  CHECK(nvm.read(0, r, 4));
  CHECK_EQ(r[0], 0xFF);  // starts erased
  CHECK(nvm.write(0, b, 4));
  const uint8_t more[1] = {0xF3};
  CHECK(nvm.write(0, more, 1));  // programming only clears bits: 0x0F & 0xF3
  CHECK(nvm.read(0, r, 4));
  CHECK_EQ(r[0], 0x03);
  CHECK_EQ(r[3], 0xAA);
  CHECK(nvm.erase(0, 2));
  CHECK(nvm.read(0, r, 4));
  CHECK_EQ(r[0], 0xFF);
  CHECK_EQ(r[2], 0x00);
  CHECK(!nvm.read(62, r, 4));  // out of bounds
  CHECK(!nvm.write(63, b, 2));
  // Cut after 3 bytes: the first 3 land, the rest and later calls do not.
  nvm.fill(0xFF);
  nvm.cut_after(3);
  CHECK(!nvm.write(10, b, 4));
  CHECK(nvm.power_cut());
  CHECK(!nvm.erase(0, 1));
  nvm.cut_after(-1);
  CHECK(nvm.read(10, r, 4));
  CHECK_EQ(r[0], 0x0F);
  CHECK_EQ(r[2], 0x00);
  CHECK_EQ(r[3], 0xFF);
  CHECK(nvm.write(20, b, 4));  // power back
}

void test_cut_at_every_byte() {
  // Reference image: two complete saves, old set newest (slot B, seq 2).
  RamNvm nvm(ParamStore::kRequiredBytes);
  ParamStore store;
  store.bind(nvm);
  float older[params::kCount];
  make_set(older, 0.1f);
  make_set(set_old, 0.3f);
  make_set(set_new, 0.7f);
  CHECK(store.save(older));
  CHECK(store.save(set_old));
  const std::vector<uint8_t> image(nvm.data(), nvm.data() + nvm.size());

  // How many bytes one save touches (erase + program).
  const uint64_t t0 = nvm.bytes_touched();
  CHECK(store.save(set_new));
  const long total = static_cast<long>(nvm.bytes_touched() - t0);
  CHECK_EQ(total, static_cast<long>(ParamStore::kSlotStride + ParamStore::kSlotBytes));

  int old_seen = 0, new_seen = 0, bad = 0, save_true_early = 0;
  for (long cut = 0; cut <= total; ++cut) {
    std::memcpy(nvm.data(), image.data(), image.size());
    nvm.cut_after(cut);
    const bool saved = store.save(set_new);
    if (saved && cut < total) ++save_true_early;
    nvm.cut_after(-1);  // reboot
    ParamStore fresh;
    fresh.bind(nvm);
    std::memset(got, 0, sizeof got);
    const LoadResult r = fresh.load(got);
    if (equal(got, set_old) && r == LoadResult::kSlotB && fresh.sequence() == 2u) {
      ++old_seen;
    } else if (equal(got, set_new) && r == LoadResult::kSlotA && fresh.sequence() == 3u) {
      ++new_seen;
    } else {
      ++bad;
      if (bad < 5) std::printf("    cut %ld: neither the old nor the new set\n", cut);
    }
    // The store keeps working after the cut: the next save lands and wins.
    if (cut % 997 == 0) {
      CHECK(fresh.save(set_new));
      CHECK(fresh.load(got) != LoadResult::kDefaults);
      CHECK(equal(got, set_new));
    }
  }
  std::printf("power cut at each of %ld byte offsets: %d old, %d new, %d bad\n", total + 1,
              old_seen, new_seen, bad);
  CHECK_EQ(bad, 0);
  CHECK_EQ(save_true_early, 0);  // save never claims success before the last byte
  CHECK_EQ(new_seen, 1);         // only the complete save (the magic is the last byte)
  CHECK_EQ(old_seen, total);
}

void test_first_save_cut() {
  // A cut during the very first save leaves a half-written slot and nothing
  // else: load reports the store corrupt (not virgin) and gives defaults.
  turbot::core::load_defaults(defaults);
  RamNvm nvm(ParamStore::kRequiredBytes);
  ParamStore store;
  store.bind(nvm);
  int virgin = 0, corrupt = 0, complete = 0, bad = 0;
  const long total = static_cast<long>(ParamStore::kSlotStride + ParamStore::kSlotBytes);
  for (long cut = 0; cut <= total; cut += 7) {
    nvm.fill(0xFF);
    nvm.cut_after(cut);
    store.save(set_new);
    nvm.cut_after(-1);
    const LoadResult r = store.load(got);
    if (r == LoadResult::kDefaultsEmpty && equal(got, defaults)) {
      ++virgin;  // cut before any byte changed its value (erase of erased flash)
    } else if (r == LoadResult::kDefaults && equal(got, defaults)) {
      ++corrupt;
    } else if (r == LoadResult::kSlotA && equal(got, set_new)) {
      ++complete;
    } else {
      ++bad;
    }
  }
  CHECK_EQ(bad, 0);
  CHECK(virgin > 0);
  CHECK(corrupt > 0);
}

void test_file_nvm() {
  char path[] = "/tmp/turbot_nvm_XXXXXX";
  const int fd = mkstemp(path);
  CHECK(fd >= 0);
  close(fd);
  std::remove(path);  // open() must create it
  {
    turbot::sim::FileNvm nvm;
    CHECK(nvm.open(path, ParamStore::kRequiredBytes));
    CHECK_EQ(nvm.size(), ParamStore::kRequiredBytes);
    ParamStore store;
    store.bind(nvm);
    CHECK(store.load(got) == LoadResult::kDefaultsEmpty);
    CHECK(store.save(set_old));
    CHECK(store.save(set_new));
    uint8_t r[2];
    CHECK(!nvm.read(ParamStore::kRequiredBytes - 1, r, 2));
  }
  {
    // A restart of the process finds the last set.
    turbot::sim::FileNvm nvm;
    CHECK(nvm.open(path, ParamStore::kRequiredBytes));
    ParamStore store;
    store.bind(nvm);
    CHECK(store.load(got) == LoadResult::kSlotB);
    CHECK(equal(got, set_new));
    CHECK_EQ(store.sequence(), 2u);
  }
  turbot::sim::FileNvm closed;
  CHECK(!closed.is_open());
  uint8_t r[1];
  CHECK(!closed.read(0, r, 1));
  CHECK(!closed.open("/nonexistent-dir/x", 16));
  std::remove(path);
}

}  // namespace

int main() {
  test_ram_nvm_semantics();
  test_cut_at_every_byte();
  test_first_save_cut();
  test_file_nvm();
  return check::finish("test_sim_param_store");
}
