// C runtime start-up shared by every target image (replaces crt0 and
// __libc_init_array, which -nostartfiles leaves out): copy .data, zero .bss,
// run constructors, call main. The linker scripts (firmware/target/ld/
// sections.ld) define the symbols used here.
#include <cstdint>

#include "runtime/runtime.h"

extern "C" {
extern uint32_t __data_load__[];
extern uint32_t __data_start__[];
extern uint32_t __data_end__[];
extern uint32_t __bss_start__[];
extern uint32_t __bss_end__[];
using InitFn = void (*)();
extern InitFn __preinit_array_start[];
extern InitFn __preinit_array_end[];
extern InitFn __init_array_start[];
extern InitFn __init_array_end[];

// C++ may not call main(); the program's main under another name may be.
int turbot_program_main() __asm__("main");

void turbot_enable_fpu(void) {
  // SCB->CPACR (0xE000ED88): CP10 and CP11 full access (bits 20..23). The
  // barriers make the change visible before the next instruction (ARMv7-M
  // ARM, B3.2.20); until then any VFP instruction would UsageFault.
  volatile uint32_t* const cpacr = reinterpret_cast<volatile uint32_t*>(0xE000ED88u);
  *cpacr = *cpacr | (0xFu << 20);
  __asm__ volatile("dsb\n\tisb" ::: "memory");
}

void turbot_runtime_start(void) {
  // Word loops written out (volatile pointers) so the compiler does not turn
  // them into memcpy/memset calls before the C library is usable.
  volatile uint32_t* dst = __data_start__;
  const volatile uint32_t* src = __data_load__;
  while (dst < __data_end__) *dst++ = *src++;
  for (volatile uint32_t* p = __bss_start__; p < __bss_end__; ++p) *p = 0;
  for (InitFn* f = __preinit_array_start; f < __preinit_array_end; ++f) (*f)();
  for (InitFn* f = __init_array_start; f < __init_array_end; ++f) (*f)();
  turbot_board_exit(turbot_program_main());
}
}
