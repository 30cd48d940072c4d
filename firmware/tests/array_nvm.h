// A flash-like NVM over a static array for the core's tests (no OS, so it
// also runs on the emulated Cortex-M4F): erase sets 0xFF, programming can
// only clear bits. Counts erases and writes; fail_writes refuses both.
#pragma once

#include <cstddef>
#include <cstdint>
#include <cstring>

#include "core/param_store.h"
#include "hal/hal.h"

namespace test_nvm {

class ArrayNvm : public turbot::hal::Nvm {
 public:
  static constexpr size_t kBytes = turbot::core::ParamStore::kRequiredBytes;
  uint8_t mem[kBytes];
  bool fail_writes = false;
  int writes = 0;  // erases + writes accepted
  ArrayNvm() { std::memset(mem, 0xFF, sizeof mem); }
  size_t size() const override { return kBytes; }
  bool read(size_t off, void* dst, size_t len) override {
    if (off + len > kBytes) return false;
    std::memcpy(dst, mem + off, len);
    return true;
  }
  bool erase(size_t off, size_t len) override {
    if (off + len > kBytes || fail_writes) return false;
    ++writes;
    std::memset(mem + off, 0xFF, len);
    return true;
  }
  bool write(size_t off, const void* src, size_t len) override {
    if (off + len > kBytes || fail_writes) return false;
    ++writes;
    const auto* p = static_cast<const uint8_t*>(src);
    for (size_t i = 0; i < len; ++i) mem[off + i] &= p[i];
    return true;
  }
};

}  // namespace test_nvm
