#include "stm32g474/flash_nvm.h"

#include <cstring>

#include "stm32g474/irq.h"
#include "stm32g474/registers.h"

namespace turbot::target::g474 {
namespace {

using namespace flash;

bool wait_idle() {
  while ((reg(kFlashR, kSr) & kSrBsy) != 0) {
  }
  const uint32_t errors = reg(kFlashR, kSr) & kSrErrors;
  reg(kFlashR, kSr) = errors | kSrEop;  // write 1 to clear
  return errors == 0;
}

void unlock() {
  if ((reg(kFlashR, kCr) & kCrLock) != 0) {
    reg(kFlashR, kKeyr) = kKey1;
    reg(kFlashR, kKeyr) = kKey2;
  }
}

void lock() { reg(kFlashR, kCr) |= kCrLock; }

bool in_range(size_t offset, size_t len, size_t size) {
  return offset <= size && len <= size - offset;
}

}  // namespace

bool FlashNvm::read(size_t offset, void* dst, size_t len) {
  if (!in_range(offset, len, kBytes)) return false;
  // Memory-mapped; an uncorrectable ECC error would raise an NMI (the NMI
  // handler makes the drives safe), a correctable one is fixed on the fly.
  std::memcpy(dst, reinterpret_cast<const void*>(kBase + offset), len);
  return true;
}

bool FlashNvm::erase(size_t offset, size_t len) {
  if (!in_range(offset, len, kBytes) || offset % kFlashPageBytes != 0 ||
      len % kFlashPageBytes != 0) {
    return false;
  }
  assembler_.forget(offset, len);
  unlock();
  bool ok = wait_idle();
  for (size_t off = offset; ok && off < offset + len; off += kFlashPageBytes) {
    // Page number within bank 2 (BKER = 1): 0x0807E000 is page 124.
    const uint32_t page = (kBase + off - kFlashBank2) / kFlashPageBytes;
    reg(kFlashR, kCr) = kCrPer | kCrBker | (page << kCrPnbShift);
    reg(kFlashR, kCr) |= kCrStrt;
    ok = wait_idle();
  }
  reg(kFlashR, kCr) &= ~(kCrPer | kCrBker);
  lock();
  return ok;
}

bool FlashNvm::program(uint32_t index, const uint8_t (&bytes)[8]) {
  uint32_t words[2];
  std::memcpy(words, bytes, sizeof words);
  volatile uint32_t* dst = reinterpret_cast<volatile uint32_t*>(kBase + index * 8u);
  unlock();
  bool ok = wait_idle();
  if (ok) {
    reg(kFlashR, kCr) |= kCrPg;
    {
      // The two words of a double word must be written back to back
      // (RM0440 3.3.7); an interrupt in between is harmless but keeps the
      // controller waiting, so do not allow one.
      CriticalSection cs;
      dst[0] = words[0];
      dst[1] = words[1];
    }
    ok = wait_idle();
    reg(kFlashR, kCr) &= ~kCrPg;
  }
  lock();
  return ok;
}

bool FlashNvm::erased(uint32_t index) {
  const uint8_t* dw = reinterpret_cast<const uint8_t*>(kBase + index * 8u);
  for (int k = 0; k < 8; ++k) {
    if (dw[k] != 0xFF) return false;
  }
  return true;
}

bool FlashNvm::write(size_t offset, const void* src, size_t len) {
  if (!in_range(offset, len, kBytes)) return false;
  return assembler_.write(*this, offset, static_cast<const uint8_t*>(src), len);
}

}  // namespace turbot::target::g474
