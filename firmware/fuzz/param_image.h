// Parameter-store image helpers shared by fuzz_param_store and make_corpus:
// the slot layout is the one documented in firmware/core/param_store.h.
#pragma once

#include <cstdint>
#include <cstring>

#include "core/param_store.h"

namespace fuzz {

using turbot::core::ParamStore;

// Rewrite the CRC (and magic) of the slot at base so its contents, whatever
// they are, pass the integrity check and the fuzzer reaches the header and
// per-value range checks behind it.
inline void seal_slot(uint8_t* mem, size_t base) {
  const uint32_t magic = ParamStore::kMagic;
  std::memcpy(mem + base, &magic, 4);
  const size_t crc_at = base + ParamStore::kCrcEndBytes - 4;
  const uint32_t crc = turbot::core::crc32(mem + base, ParamStore::kCrcEndBytes - 4);
  std::memcpy(mem + crc_at, &crc, 4);
}

}  // namespace fuzz
