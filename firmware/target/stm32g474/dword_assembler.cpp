#include "stm32g474/dword_assembler.h"

namespace turbot::target::g474 {

bool DoubleWordAssembler::write(Backend& backend, size_t offset, const uint8_t* src, size_t len) {
  for (size_t i = 0; i < len; ++i) {
    const size_t at = offset + i;
    const uint32_t index = static_cast<uint32_t>(at / 8);
    const uint8_t bit = static_cast<uint8_t>(1u << (at % 8));
    Open* entry = nullptr;
    for (Open& o : open_) {
      if (o.used && o.index == index) entry = &o;
    }
    if (entry == nullptr) {
      if (!backend.erased(index)) return false;  // programmed since the erase
      for (Open& o : open_) {
        if (!o.used) {
          o = Open{};
          o.used = true;
          o.index = index;
          for (uint8_t& b : o.bytes) b = 0xFF;
          entry = &o;
          break;
        }
      }
      if (entry == nullptr) return false;  // too many double words open
    }
    if ((entry->mask & bit) != 0) return false;  // the same byte twice
    entry->bytes[at % 8] = src[i];
    entry->mask = static_cast<uint8_t>(entry->mask | bit);
    if (entry->mask == 0xFF) {
      const bool ok = backend.program(entry->index, entry->bytes);
      *entry = Open{};
      if (!ok) return false;
    }
  }
  return true;
}

void DoubleWordAssembler::forget(size_t offset, size_t len) {
  for (Open& o : open_) {
    const size_t at = static_cast<size_t>(o.index) * 8;
    if (o.used && at >= offset && at < offset + len) o = Open{};
  }
}

int DoubleWordAssembler::open_count() const {
  int n = 0;
  for (const Open& o : open_) n += o.used ? 1 : 0;
  return n;
}

}  // namespace turbot::target::g474
