// libFuzzer harness: arbitrary bytes as the NVM content seen by
// ParamStore::load. Input: byte 0 = flags, then up to two slot images.
//   flags bit 0/1: reseal slot A/B (valid magic + CRC over whatever the
//                  input put there), so header and range checks get fuzzed
//   flags bit 2:   NVM one byte too small (must load defaults)
//   bytes 1 .. 1+S-1 -> slot A at offset 0, the next S bytes -> slot B at
//   offset 4096 (S = ParamStore::kSlotBytes); unfilled bytes stay erased 0xFF.
// Invariants (__builtin_trap on violation): load never crashes; every loaded
// value passes check_param; a default result gives exactly the defaults; a
// slot result gives exactly that slot's stored values; a virgin result only
// comes from a fully erased store.
#include <cstddef>
#include <cstdint>
#include <cstring>

#include "core/param_store.h"
#include "core/params_access.h"
#include "param_image.h"
#include "sim/sim_hal.h"
#include "turbot_params.h"

namespace {

using turbot::core::LoadResult;
using turbot::core::ParamStore;
namespace params = turbot::params;

bool same_bits(float a, float b) { return std::memcmp(&a, &b, sizeof a) == 0; }

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  const uint8_t flags = data[0];
  const bool small = (flags & 4) != 0;
  static turbot::sim::RamNvm full(ParamStore::kRequiredBytes);
  static turbot::sim::RamNvm tiny(ParamStore::kRequiredBytes - 1);
  turbot::sim::RamNvm& nvm = small ? tiny : full;
  nvm.fill(0xFF);
  uint8_t* mem = nvm.data();
  const size_t body = size - 1;
  const size_t a_len = body < ParamStore::kSlotBytes ? body : ParamStore::kSlotBytes;
  std::memcpy(mem, data + 1, a_len);
  if (body > ParamStore::kSlotBytes) {
    size_t b_len = body - ParamStore::kSlotBytes;
    if (b_len > ParamStore::kSlotBytes) b_len = ParamStore::kSlotBytes;
    if (ParamStore::kSlotStride + b_len > nvm.size()) b_len = nvm.size() - ParamStore::kSlotStride;
    std::memcpy(mem + ParamStore::kSlotStride, data + 1 + ParamStore::kSlotBytes, b_len);
  }
  if (flags & 1) fuzz::seal_slot(mem, 0);
  if ((flags & 2) && ParamStore::kSlotStride + ParamStore::kSlotBytes <= nvm.size())
    fuzz::seal_slot(mem, ParamStore::kSlotStride);

  bool erased = true;
  for (size_t i = 0; i < nvm.size(); ++i) erased = erased && mem[i] == 0xFF;

  ParamStore store;
  store.bind(nvm);
  static float values[params::kCount];
  for (float& v : values) v = -12345.0f;  // sentinel: load must overwrite every value
  const LoadResult res = store.load(values);

  for (int i = 0; i < params::kCount; ++i) {
    if (turbot::core::check_param(i, values[i]) != 0) __builtin_trap();
  }
  switch (res) {
    case LoadResult::kDefaultsEmpty:
      if (!erased || small) __builtin_trap();
      [[fallthrough]];
    case LoadResult::kDefaults:
      for (int i = 0; i < params::kCount; ++i) {
        if (!same_bits(values[i], params::kTable[i].default_value)) __builtin_trap();
      }
      break;
    case LoadResult::kSlotA:
    case LoadResult::kSlotB: {
      if (small) __builtin_trap();
      const size_t base = res == LoadResult::kSlotA ? 0 : ParamStore::kSlotStride;
      for (int i = 0; i < params::kCount; ++i) {
        float stored;
        std::memcpy(&stored, mem + base + ParamStore::kHeaderBytes + 4u * i, 4);
        if (!same_bits(values[i], stored)) __builtin_trap();
      }
      break;
    }
    default:
      __builtin_trap();  // not a LoadResult
  }
  return 0;
}
