#include "core/param_store.h"

#include <cstring>

#include "core/params_access.h"

namespace turbot::core {
namespace {

// Nibble-table CRC-32/IEEE: 64 bytes of table instead of 1 KiB, ~2x slower
// than the byte table, fast enough for a 2.5 KiB slot at load time.
constexpr uint32_t kCrcNibble[16] = {0x00000000u, 0x1DB71064u, 0x3B6E20C8u, 0x26D930ACu,
                                     0x76DC4190u, 0x6B6B51F4u, 0x4DB26158u, 0x5005713Cu,
                                     0xEDB88320u, 0xF00F9344u, 0xD6D6A3E8u, 0xCB61B38Cu,
                                     0x9B64C2B0u, 0x86D3D2D4u, 0xA00AE278u, 0xBDBDF21Cu};

void put_u16(uint8_t* p, uint16_t v) {
  p[0] = static_cast<uint8_t>(v);
  p[1] = static_cast<uint8_t>(v >> 8);
}
void put_u32(uint8_t* p, uint32_t v) {
  for (int i = 0; i < 4; ++i) p[i] = static_cast<uint8_t>(v >> (8 * i));
}
uint16_t get_u16(const uint8_t* p) { return static_cast<uint16_t>(p[0] | (p[1] << 8)); }
uint32_t get_u32(const uint8_t* p) {
  return static_cast<uint32_t>(p[0]) | (static_cast<uint32_t>(p[1]) << 8) |
         (static_cast<uint32_t>(p[2]) << 16) | (static_cast<uint32_t>(p[3]) << 24);
}
uint32_t float_bits(float f) {
  uint32_t u;
  std::memcpy(&u, &f, sizeof u);
  return u;
}
float bits_float(uint32_t u) {
  float f;
  std::memcpy(&f, &u, sizeof f);
  return f;
}

// True when sequence a is newer than b, modulo 2^32 (RFC 1982 style): a save
// every second would take 136 years to wrap, but the compare costs nothing.
bool newer(uint32_t a, uint32_t b) { return static_cast<int32_t>(a - b) > 0; }

constexpr size_t kValuesOffset = ParamStore::kHeaderBytes;
constexpr size_t kCrcOffset = kValuesOffset + 4u * params::kCount;
constexpr size_t kChunk = 64;  // bytes read per NVM call (stack-friendly)

}  // namespace

uint32_t crc32(const void* data, size_t len, uint32_t crc) {
  const auto* p = static_cast<const uint8_t*>(data);
  crc = ~crc;
  for (size_t i = 0; i < len; ++i) {
    crc ^= p[i];
    crc = (crc >> 4) ^ kCrcNibble[crc & 0x0Fu];
    crc = (crc >> 4) ^ kCrcNibble[crc & 0x0Fu];
  }
  return ~crc;
}

bool ParamStore::usable() const { return nvm_ != nullptr && nvm_->size() >= kRequiredBytes; }

bool ParamStore::slot_valid(int slot, uint32_t* sequence) {
  if (!usable() || slot < 0 || slot > 1) return false;
  const size_t base = static_cast<size_t>(slot) * kSlotStride;
  uint8_t hdr[kHeaderBytes];
  if (!nvm_->read(base, hdr, sizeof hdr)) return false;
  if (get_u32(hdr) != kMagic || get_u16(hdr + 4) != kFormatVersion ||
      get_u16(hdr + 6) != params::kCount) {
    return false;
  }
  // Stream the values: CRC and per-value range check in one pass, without a
  // second copy of the set on the stack.
  uint32_t crc = crc32(hdr, sizeof hdr);
  uint8_t buf[kChunk];
  int index = 0;
  for (size_t off = kValuesOffset; off < kCrcOffset; off += kChunk) {
    const size_t n = (kCrcOffset - off) < kChunk ? (kCrcOffset - off) : kChunk;
    if (!nvm_->read(base + off, buf, n)) return false;
    crc = crc32(buf, n, crc);
    for (size_t k = 0; k + 4 <= n; k += 4) {
      if (check_param(index++, bits_float(get_u32(buf + k))) != 0) return false;
    }
  }
  uint8_t stored[4];
  if (!nvm_->read(base + kCrcOffset, stored, sizeof stored)) return false;
  if (get_u32(stored) != crc) return false;
  if (sequence != nullptr) *sequence = get_u32(hdr + 8);
  return true;
}

bool ParamStore::slot_erased(int slot) {
  const size_t base = static_cast<size_t>(slot) * kSlotStride;
  uint8_t buf[kChunk];
  for (size_t off = 0; off < kSlotBytes; off += kChunk) {
    const size_t n = (kSlotBytes - off) < kChunk ? (kSlotBytes - off) : kChunk;
    if (!nvm_->read(base + off, buf, n)) return false;
    for (size_t k = 0; k < n; ++k) {
      if (buf[k] != 0xFF) return false;
    }
  }
  return true;
}

bool ParamStore::read_values(int slot, float (&values)[params::kCount]) {
  const size_t base = static_cast<size_t>(slot) * kSlotStride + kValuesOffset;
  uint8_t buf[4];
  for (int i = 0; i < params::kCount; ++i) {
    if (!nvm_->read(base + 4u * static_cast<size_t>(i), buf, 4)) return false;
    values[i] = bits_float(get_u32(buf));
  }
  return true;
}

LoadResult ParamStore::load(float (&values)[params::kCount]) {
  sequence_ = 0;
  if (!usable()) {
    load_defaults(values);
    return last_load_ = LoadResult::kDefaults;
  }
  uint32_t seq[2] = {0, 0};
  const bool ok[2] = {slot_valid(0, &seq[0]), slot_valid(1, &seq[1])};
  int pick = -1;
  if (ok[0] && ok[1]) {
    pick = newer(seq[1], seq[0]) ? 1 : 0;
  } else if (ok[0]) {
    pick = 0;
  } else if (ok[1]) {
    pick = 1;
  }
  if (pick >= 0) {
    // The slot was validated a moment ago; a read failing now is a failing
    // device, and a half-filled array must not escape.
    if (read_values(pick, values)) {
      sequence_ = seq[pick];
      return last_load_ = (pick == 0 ? LoadResult::kSlotA : LoadResult::kSlotB);
    }
  }
  load_defaults(values);
  const bool virgin = pick < 0 && slot_erased(0) && slot_erased(1);
  return last_load_ = (virgin ? LoadResult::kDefaultsEmpty : LoadResult::kDefaults);
}

bool ParamStore::save(const float (&values)[params::kCount]) {
  if (!usable() || !check_all(values)) return false;
  uint32_t seq[2] = {0, 0};
  const bool ok[2] = {slot_valid(0, &seq[0]), slot_valid(1, &seq[1])};
  // Target: an invalid slot if there is one (A first), else the older one.
  int target;
  uint32_t newest;
  if (ok[0] && ok[1]) {
    const bool b_newer = newer(seq[1], seq[0]);
    target = b_newer ? 0 : 1;
    newest = b_newer ? seq[1] : seq[0];
  } else if (ok[0]) {
    target = 1;
    newest = seq[0];
  } else if (ok[1]) {
    target = 0;
    newest = seq[1];
  } else {
    target = 0;
    newest = 0;
  }
  const uint32_t next = newest + 1;
  const size_t base = static_cast<size_t>(target) * kSlotStride;

  if (!nvm_->erase(base, kSlotStride)) return false;
  // Values first, then version/count/sequence, CRC, and the magic last: until
  // the last magic byte lands, the slot cannot pass validation.
  uint8_t hdr[kHeaderBytes];
  put_u32(hdr, kMagic);
  put_u16(hdr + 4, kFormatVersion);
  put_u16(hdr + 6, static_cast<uint16_t>(params::kCount));
  put_u32(hdr + 8, next);
  uint32_t crc = crc32(hdr, sizeof hdr);
  uint8_t buf[kChunk];
  size_t fill = 0;
  size_t off = kValuesOffset;
  for (int i = 0; i < params::kCount; ++i) {
    put_u32(buf + fill, float_bits(values[i]));
    fill += 4;
    if (fill == kChunk || i == params::kCount - 1) {
      crc = crc32(buf, fill, crc);
      if (!nvm_->write(base + off, buf, fill)) return false;
      off += fill;
      fill = 0;
    }
  }
  if (!nvm_->write(base + 4, hdr + 4, kHeaderBytes - 4)) return false;
  uint8_t crc_bytes[kSlotBytes - kCrcOffset] = {};  // CRC + padding
  put_u32(crc_bytes, crc);
  if (!nvm_->write(base + kCrcOffset, crc_bytes, sizeof crc_bytes)) return false;
  if (!nvm_->write(base, hdr, 4)) return false;

  // Read back: only a verified slot counts as saved.
  uint32_t got = 0;
  if (!slot_valid(target, &got) || got != next) return false;
  sequence_ = next;
  return true;
}

}  // namespace turbot::core
