// Two-slot, versioned, CRC-32 protected parameter store over hal::Nvm.
//
// Layout (little-endian), each slot at a 4 KiB boundary (a flash page multiple):
//   offset 0   u32 magic 'TBPS' (0x53504254; no 0xFF byte, so a half-written
//              magic never reads as valid)
//          4   u16 format version      6  u16 parameter count
//          8   u32 sequence number (wraps; compared modulo 2^32)
//         12   count x f32 values
//   12 + 4 n   u32 CRC-32/IEEE over bytes 0 .. 12 + 4 n - 1
//   16 + 4 n   zero padding to a multiple of 8 bytes (written with the CRC)
// save() erases the OLDER slot (or an invalid one) and programs it in the
// order values, version/count/sequence, CRC, magic last: a power cut at any
// byte leaves that slot invalid and the other slot, the last good set, intact.
// load() takes the valid slot with the newer sequence; a slot is valid only if
// magic, version, count, CRC and every value's range (check_param) agree.
#pragma once

#include <cstddef>
#include <cstdint>

#include "hal/hal.h"
#include "turbot_params.h"

namespace turbot::core {

// CRC-32/IEEE 802.3 (reflected poly 0xEDB88320, init and xor-out 0xFFFFFFFF;
// check value of "123456789" is 0xCBF43926). Chainable: pass the previous
// return value as crc to continue a running CRC.
uint32_t crc32(const void* data, size_t len, uint32_t crc = 0);

enum class LoadResult : uint8_t {
  kSlotA,
  kSlotB,
  kDefaults,       // no valid slot: defaults loaded, C reports PARAM_STORE_CORRUPT
  kDefaultsEmpty,  // virgin (fully erased) store: defaults, no fault
};

class ParamStore {
 public:
  static constexpr uint32_t kMagic = 0x53504254u;  // "TBPS"
  static constexpr uint16_t kFormatVersion = 1;
  static constexpr size_t kHeaderBytes = 12;
  // A slot ends on a whole flash program unit: the STM32G4 programs 64-bit
  // double words, so zero padding follows the CRC when 16 + 4 n is not a
  // multiple of 8 (an odd parameter count).
  static constexpr size_t kProgramUnitBytes = 8;
  static constexpr size_t kCrcEndBytes = kHeaderBytes + 4u * params::kCount + 4u;
  static constexpr size_t kSlotBytes =
      (kCrcEndBytes + kProgramUnitBytes - 1) / kProgramUnitBytes * kProgramUnitBytes;
  static constexpr size_t kSlotStride = 4096;
  static constexpr size_t kRequiredBytes = 2 * kSlotStride;
  static_assert(kSlotBytes <= kSlotStride, "parameter set outgrew its slot");

  void bind(hal::Nvm& nvm) { nvm_ = &nvm; }

  // Fills values from the newest valid slot, else with the defaults (the
  // result says which). An unbound or too small NVM loads defaults (kDefaults).
  LoadResult load(float (&values)[params::kCount]);

  // Writes values to the older slot with sequence + 1 and reads it back.
  // False (nothing valid lost) if the set fails check_param, the NVM is
  // unbound/too small, or an erase/write/verify fails.
  bool save(const float (&values)[params::kCount]);

  // Sequence of the newest valid slot seen by the last load()/save(), 0 if none.
  uint32_t sequence() const { return sequence_; }
  LoadResult last_load() const { return last_load_; }

  // Whether slot 0 (A) or 1 (B) holds a valid set, and its sequence.
  bool slot_valid(int slot, uint32_t* sequence = nullptr);

 private:
  bool usable() const;
  bool slot_erased(int slot);
  bool read_values(int slot, float (&values)[params::kCount]);

  hal::Nvm* nvm_ = nullptr;
  uint32_t sequence_ = 0;
  LoadResult last_load_ = LoadResult::kDefaultsEmpty;
};

}  // namespace turbot::core
