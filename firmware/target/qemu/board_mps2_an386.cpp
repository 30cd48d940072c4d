// QEMU's mps2-an386 (ARM MPS2 FPGA board with the AN386 Cortex-M4 image):
// 4 MiB code SRAM at 0x0, 4 MiB data SRAM at 0x20000000, a 25 MHz system
// clock, SysTick. The test and bench images run here under
// `qemu-system-arm -M mps2-an386 -semihosting-config enable=on,target=native`
// and talk to the host only through semihosting (runtime/semihosting.h).
#include <cstdint>
#include <cstdio>

#include "runtime/runtime.h"
#include "runtime/semihosting.h"

extern "C" {
extern uint32_t __StackTop[];
void turbot_console_flush(void);

[[noreturn]] void Reset_Handler(void) {
  turbot_enable_fpu();
  turbot_runtime_start();
}

void turbot_board_exit(int status) {
  turbot_console_flush();
  turbot::target::semihost::exit(status);
}

void turbot_board_fatal(const char* why) {
  std::printf("\nFATAL: %s\n", why);
  turbot_board_exit(134);
}

// Prints where a CPU fault happened: the exception frame's PC and LR and the
// fault status registers (ARMv7-M ARM B3.2.15..B3.2.18), then exits 135.
void turbot_fault_report(const uint32_t* frame, uint32_t exc_return) {
  const volatile uint32_t* const scb = reinterpret_cast<volatile uint32_t*>(0xE000ED00u);
  std::printf(
      "\nCPU FAULT: pc=0x%08lx lr=0x%08lx cfsr=0x%08lx hfsr=0x%08lx mmfar=0x%08lx "
      "bfar=0x%08lx exc_return=0x%08lx\n",
      static_cast<unsigned long>(frame[6]), static_cast<unsigned long>(frame[5]),
      static_cast<unsigned long>(scb[0x28 / 4]), static_cast<unsigned long>(scb[0x2C / 4]),
      static_cast<unsigned long>(scb[0x34 / 4]), static_cast<unsigned long>(scb[0x38 / 4]),
      static_cast<unsigned long>(exc_return));
  turbot_board_exit(135);
}

// Hand the stacked frame (MSP or PSP, by EXC_RETURN bit 2) to the reporter.
__attribute__((naked)) void Fault_Handler(void) {
  __asm__ volatile(
      "tst lr, #4\n\t"
      "ite eq\n\t"
      "mrseq r0, msp\n\t"
      "mrsne r0, psp\n\t"
      "mov r1, lr\n\t"
      "b turbot_fault_report\n\t");
}

void Unused_Handler(void) { turbot_board_fatal("unexpected interrupt"); }

// Weak: the profiling bench (bench/bench_tick.cpp) samples the PC from here.
__attribute__((weak)) void SysTick_Handler(void) { Unused_Handler(); }

// Cortex-M4 system exceptions; the benches poll SysTick (the profiling
// bench takes its interrupt).
using Vector = void (*)(void);
__attribute__((section(".isr_vector"), used)) const Vector g_vectors[16] = {
    reinterpret_cast<Vector>(__StackTop),  // initial MSP
    Reset_Handler,
    Unused_Handler,  // NMI
    Fault_Handler,   // HardFault
    Fault_Handler,   // MemManage
    Fault_Handler,   // BusFault
    Fault_Handler,   // UsageFault
    nullptr,
    nullptr,
    nullptr,
    nullptr,
    Unused_Handler,  // SVCall
    Unused_Handler,  // DebugMonitor
    nullptr,
    Unused_Handler,  // PendSV
    SysTick_Handler,
};
}
