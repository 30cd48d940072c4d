// STM32G474 start-up: vector table (16 system exceptions + 102 interrupts,
// RM0440 table 97), reset handler, and the fault policy of the part: any
// fault, trap or unexpected interrupt makes the drives safe directly in the
// registers (no object, no stack beyond this frame) and waits for the
// independent watchdog to reset the MCU, which boots into PREOP with the
// drives off. The reason is kept in a no-init word for the next boot.
#include <cstdint>

#include "runtime/runtime.h"
#include "stm32g474/board_pins.h"
#include "stm32g474/registers.h"

using namespace turbot::target::g474;

extern "C" {
extern uint32_t __StackTop[];

// Survives the watchdog reset (.noinit is neither loaded nor zeroed).
__attribute__((section(".noinit"))) const char* volatile g_last_fatal;

[[noreturn]] static void drives_off_and_wait() {
  __asm__ volatile("cpsid i" ::: "memory");
  // HRTIM: disable every output (ODISR); gate-driver enable low.
  reg(kHrtim1, hrtim::kCommon + hrtim::kOdisr) = 0xFFFu;
  reg(kDriveEnablePort, gpio::kBsrr) = 1u << (kDriveEnablePin + 16);
  for (;;) {
    // No kick: the IWDG resets the part within 100 ms (if it was not yet
    // started, the reset comes from the debugger or the power supervisor).
  }
}

void turbot_board_exit(int) {
  g_last_fatal = "main returned";
  drives_off_and_wait();
}

void turbot_board_fatal(const char* why) {
  g_last_fatal = why;
  drives_off_and_wait();
}

[[noreturn]] void Reset_Handler(void) {
  turbot_enable_fpu();
  turbot_runtime_start();
}

void Fault_Handler(void) { turbot_board_fatal("CPU fault"); }
void Default_Handler(void) { turbot_board_fatal("unexpected interrupt"); }
void FDCAN1_IT0_IRQHandler(void);
void TIM6_DAC_IRQHandler(void);
}

namespace {

using Vector = void (*)(void);
constexpr int kIrqCount = 102;

struct Handlers {
  Vector v[15 + kIrqCount];
};

constexpr Handlers make_handlers() {
  Handlers h{};
  for (Vector& e : h.v) e = Default_Handler;
  // System exceptions 1..15 live at h.v[0..14].
  h.v[0] = Reset_Handler;
  h.v[1] = Fault_Handler;                         // NMI (flash ECC double error, clock security)
  h.v[2] = Fault_Handler;                         // HardFault
  h.v[3] = Fault_Handler;                         // MemManage
  h.v[4] = Fault_Handler;                         // BusFault
  h.v[5] = Fault_Handler;                         // UsageFault
  for (int i = 6; i <= 9; ++i) h.v[i] = nullptr;  // reserved
  h.v[12] = nullptr;                              // reserved
  h.v[15 + 21] = FDCAN1_IT0_IRQHandler;
  h.v[15 + 54] = TIM6_DAC_IRQHandler;
  return h;
}

struct VectorTable {
  uint32_t* initial_sp;
  Handlers handlers;
};

__attribute__((section(".isr_vector"), used))
const VectorTable g_vectors = {__StackTop, make_handlers()};

}  // namespace
