// What the bare-metal runtime (startup + C/C++ support) expects from a board:
// the two ways a program ends. The QEMU board reports to the host through
// semihosting; the STM32G474 board makes the drives safe and waits for the
// independent watchdog to reset it.
#pragma once

#include <cstdint>

extern "C" {

// main() returned (test images: its value is the exit status).
[[noreturn]] void turbot_board_exit(int status);

// A fatal runtime condition (pure virtual call, assert, abort, a trap on a
// forbidden heap function, a CPU fault). why is a short constant string.
[[noreturn]] void turbot_board_fatal(const char* why);

// Enable the FPU (CP10/CP11 full access) before any floating-point
// instruction runs; called first thing by every reset handler.
void turbot_enable_fpu(void);

// Copy .data from flash, zero .bss, run the static constructors, call main,
// hand its status to turbot_board_exit. Called by the reset handlers.
[[noreturn]] void turbot_runtime_start(void);
}
