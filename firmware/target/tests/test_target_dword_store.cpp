// The STM32G4 flash rule meets the core's parameter store: flash programs
// 64-bit double words once per erase (ECC), the store writes byte ranges.
// FlashNvm bridges them with DoubleWordAssembler; here the same assembler
// runs over a RAM flash that enforces the rule, with the real ParamStore on
// top, including a power cut after every possible double-word program.
#include <cstring>

#include "check.h"
#include "core/param_store.h"
#include "core/params_access.h"
#include "stm32g474/dword_assembler.h"
#include "turbot_params.h"

namespace {

using turbot::core::LoadResult;
using turbot::core::ParamStore;
using turbot::target::g474::DoubleWordAssembler;
namespace params = turbot::params;

constexpr size_t kBytes = 8192;
constexpr size_t kPage = 2048;

// Flash with the G4's rules: erase by 2 KiB page, program a double word once
// per erase, and a power cut after `budget` programs (later ones are lost).
class G4Flash final : public DoubleWordAssembler::Backend {
 public:
  G4Flash() { erase_all(); }
  void erase_all() {
    std::memset(mem, 0xFF, sizeof mem);
    std::memset(programmed, 0, sizeof programmed);
  }
  bool program(uint32_t index, const uint8_t (&bytes)[8]) override {
    if (index >= kBytes / 8) return false;
    if (programmed[index]) {
      ++violations;  // would be PROGERR on the part
      return false;
    }
    if (budget == 0) return true;  // power gone: the CPU "thinks" it worked
    if (budget > 0) --budget;
    std::memcpy(mem + index * 8, bytes, 8);
    programmed[index] = true;
    ++programs;
    return true;
  }
  bool erased(uint32_t index) override {
    if (programmed[index]) return false;
    for (int k = 0; k < 8; ++k) {
      if (mem[index * 8 + k] != 0xFF) return false;
    }
    return true;
  }
  uint8_t mem[kBytes];
  bool programmed[kBytes / 8];
  long budget = -1;  // -1: unlimited
  int violations = 0;
  int programs = 0;
};

// The FlashNvm logic (erase by page, writes through the assembler) on G4Flash.
class G4Nvm final : public turbot::hal::Nvm {
 public:
  explicit G4Nvm(G4Flash& f) : flash_(f) {}
  size_t size() const override { return kBytes; }
  bool read(size_t off, void* dst, size_t len) override {
    if (off > kBytes || len > kBytes - off) return false;
    std::memcpy(dst, flash_.mem + off, len);
    return true;
  }
  bool erase(size_t off, size_t len) override {
    if (off % kPage != 0 || len % kPage != 0 || off + len > kBytes) return false;
    if (flash_.budget == 0) return true;  // no power: nothing erased
    std::memset(flash_.mem + off, 0xFF, len);
    std::memset(flash_.programmed + off / 8, 0, len / 8);
    assembler.forget(off, len);
    return true;
  }
  bool write(size_t off, const void* src, size_t len) override {
    if (off > kBytes || len > kBytes - off) return false;
    return assembler.write(flash_, off, static_cast<const uint8_t*>(src), len);
  }
  DoubleWordAssembler assembler;

 private:
  G4Flash& flash_;
};

// A valid set that differs from the defaults in one parameter.
void make_set(float (&v)[params::kCount], float mix) {
  turbot::core::load_defaults(v);
  for (int i = 0; i < params::kCount; ++i) {
    const float lo = params::kTable[i].min, hi = params::kTable[i].max;
    if (hi > lo) {
      v[i] = lo + mix * (hi - lo);
      return;
    }
  }
}

bool same(const float (&a)[params::kCount], const float (&b)[params::kCount]) {
  return std::memcmp(a, b, sizeof a) == 0;
}

void test_save_load_roundtrip_programs_each_double_word_once() {
  G4Flash flash;
  G4Nvm nvm(flash);
  ParamStore store;
  store.bind(nvm);
  float first[params::kCount], second[params::kCount], got[params::kCount];
  make_set(first, 0.25f);
  make_set(second, 0.75f);
  CHECK(store.save(first));
  CHECK_EQ(nvm.assembler.open_count(), 0);  // every double word completed
  const int per_save = flash.programs;
  // The slot's bytes, rounded up to whole double words, each programmed once.
  CHECK_EQ(per_save, static_cast<int>((ParamStore::kSlotBytes + 7) / 8));
  CHECK(store.save(second));
  CHECK(store.save(first));
  CHECK_EQ(flash.violations, 0);
  CHECK_EQ(nvm.assembler.open_count(), 0);
  ParamStore fresh;
  fresh.bind(nvm);
  const LoadResult r = fresh.load(got);
  CHECK(r == LoadResult::kSlotA || r == LoadResult::kSlotB);
  CHECK(same(got, first));
  CHECK_EQ(fresh.sequence(), 3u);
}

void test_power_cut_after_any_program_keeps_the_last_good_set() {
  float first[params::kCount], second[params::kCount], got[params::kCount];
  make_set(first, 0.25f);
  make_set(second, 0.75f);
  int programs_per_save = 0;
  {
    G4Flash probe;
    G4Nvm nvm(probe);
    ParamStore store;
    store.bind(nvm);
    store.save(first);
    programs_per_save = probe.programs;
  }
  int kept_first = 0, got_second = 0, bad = 0;
  for (int cut = 0; cut <= programs_per_save; ++cut) {
    G4Flash flash;
    G4Nvm nvm(flash);
    ParamStore store;
    store.bind(nvm);
    if (!store.save(first)) ++bad;
    flash.budget = cut;  // power fails after `cut` more programs
    store.save(second);
    flash.budget = -1;  // reboot
    ParamStore after;
    G4Nvm nvm2(flash);  // a fresh assembler: RAM did not survive
    after.bind(nvm2);
    const LoadResult r = after.load(got);
    if (r != LoadResult::kSlotA && r != LoadResult::kSlotB) {
      ++bad;
    } else if (same(got, first)) {
      ++kept_first;
    } else if (same(got, second)) {
      ++got_second;
    } else {
      ++bad;
    }
    if (flash.violations != 0) ++bad;
  }
  CHECK_EQ(bad, 0);
  // Only the cut after the very last program (the magic's double word) may
  // leave the new set: the commit point is that single program.
  CHECK_EQ(got_second, 1);
  CHECK_EQ(kept_first, programs_per_save);
}

void test_assembler_refusals() {
  G4Flash flash;
  DoubleWordAssembler a;
  const uint8_t b[16] = {1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16};
  CHECK(a.write(flash, 0, b, 8));  // one full double word: programmed
  CHECK_EQ(flash.programs, 1);
  CHECK(!a.write(flash, 4, b, 1));  // into a programmed double word
  CHECK(a.write(flash, 9, b, 1));   // opens double word 1
  CHECK(!a.write(flash, 9, b, 1));  // the same byte twice
  CHECK(a.write(flash, 17, b, 1));
  CHECK(a.write(flash, 25, b, 1));
  CHECK(a.write(flash, 33, b, 1));
  CHECK_EQ(a.open_count(), 4);
  CHECK(!a.write(flash, 41, b, 1));  // a fifth open double word
  a.forget(0, 64);
  CHECK_EQ(a.open_count(), 0);
  CHECK_EQ(flash.violations, 0);
}

}  // namespace

int main() {
  test_save_load_roundtrip_programs_each_double_word_once();
  test_power_cut_after_any_program_keeps_the_last_good_set();
  test_assembler_refusals();
  return check::finish("test_target_dword_store");
}
