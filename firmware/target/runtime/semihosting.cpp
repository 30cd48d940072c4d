#include "runtime/semihosting.h"

namespace turbot::target::semihost {
namespace {

// Operation numbers of the ARM semihosting specification v2 (ARM IHI 0069).
constexpr uint32_t kSysOpen = 0x01;
constexpr uint32_t kSysWrite = 0x05;
constexpr uint32_t kSysWrite0 = 0x04;
constexpr uint32_t kSysClock = 0x10;
constexpr uint32_t kSysExitExtended = 0x20;
constexpr uint32_t kAdpStoppedApplicationExit = 0x20026;
constexpr uint32_t kOpenModeWrite = 4;  // "w"

// r0 = operation, r1 = argument (usually a pointer to a parameter block);
// the result comes back in r0. The memory clobber keeps the block written
// before the trap and read after it.
uint32_t call(uint32_t op, const void* arg) {
  register uint32_t r0 __asm__("r0") = op;
  register const void* r1 __asm__("r1") = arg;
  __asm__ volatile("bkpt 0xAB" : "+r"(r0) : "r"(r1) : "memory");
  return r0;
}

int32_t stdout_handle() {
  static int32_t handle = -2;  // -2: not opened yet, -1: open failed
  if (handle == -2) {
    static const char kTty[] = ":tt";
    const uint32_t block[3] = {reinterpret_cast<uint32_t>(kTty), kOpenModeWrite, sizeof kTty - 1};
    handle = static_cast<int32_t>(call(kSysOpen, block));
  }
  return handle;
}

}  // namespace

void write_stdout(const char* text, size_t len) {
  if (len == 0) return;
  const int32_t h = stdout_handle();
  if (h >= 0) {
    const uint32_t block[3] = {static_cast<uint32_t>(h), reinterpret_cast<uint32_t>(text),
                               static_cast<uint32_t>(len)};
    call(kSysWrite, block);
    return;
  }
  // No file handles: SYS_WRITE0 needs a terminated string, send it in pieces.
  char piece[65];
  while (len > 0) {
    const size_t n = len < 64 ? len : 64;
    for (size_t i = 0; i < n; ++i) piece[i] = text[i];
    piece[n] = '\0';
    call(kSysWrite0, piece);
    text += n;
    len -= n;
  }
}

void exit(int status) {
  const uint32_t block[2] = {kAdpStoppedApplicationExit, static_cast<uint32_t>(status)};
  call(kSysExitExtended, block);
  // Only reached without a semihosting host: stop here.
  for (;;) __asm__ volatile("bkpt 0x00");
}

uint32_t clock_cs() { return call(kSysClock, nullptr); }

}  // namespace turbot::target::semihost
