// ARM semihosting (the debugger/emulator services behind `bkpt 0xAB`): the
// only way a QEMU test image talks to the host. Used by the test and bench
// images only; the STM32G474 image has no debugger attached and must not
// execute a BKPT (it would hard-fault without one), so it never links this.
#pragma once

#include <cstddef>
#include <cstdint>

namespace turbot::target::semihost {

// Write len bytes to the host's stdout (":tt" opened for writing).
void write_stdout(const char* text, size_t len);

// End the emulation with a process exit status the host sees (SYS_EXIT_EXTENDED,
// ADP_Stopped_ApplicationExit + status; QEMU exits with that status).
[[noreturn]] void exit(int status);

// Host wall-clock centiseconds since the program started (SYS_CLOCK). For
// logs only: it is host time, not the emulated instruction clock.
uint32_t clock_cs();

}  // namespace turbot::target::semihost
