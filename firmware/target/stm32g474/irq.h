// Interrupt plumbing for the G474 board: PRIMASK critical sections (the only
// state shared between the 1 kHz loop and the ISRs is the CAN rings and the
// tick counter) and NVIC enables with a priority.
#pragma once

#include <cstdint>

#include "stm32g474/registers.h"

namespace turbot::target::g474 {

// Interrupt numbers used (RM0440 table 97 / stm32g474xx.h IRQn_Type).
inline constexpr int kIrqFdcan1It0 = 21;
inline constexpr int kIrqTim6Dac = 54;
inline constexpr int kIrqHrtimFlt = 73;

// Priorities (4 bits, lower = more urgent): the CAN RX ISR may preempt the
// tick interrupt so an e-stop frame is taken off the controller at once.
inline constexpr uint8_t kPrioFdcan = 1;
inline constexpr uint8_t kPrioTick = 2;

class CriticalSection {
 public:
  CriticalSection() {
    __asm__ volatile("mrs %0, primask\n\tcpsid i" : "=r"(primask_) : : "memory");
  }
  ~CriticalSection() { __asm__ volatile("msr primask, %0" : : "r"(primask_) : "memory"); }
  CriticalSection(const CriticalSection&) = delete;
  CriticalSection& operator=(const CriticalSection&) = delete;

 private:
  uint32_t primask_;
};

inline void nvic_enable(int irq, uint8_t priority) {
  *reinterpret_cast<volatile uint8_t*>(kNvicIpr + static_cast<uint32_t>(irq)) =
      static_cast<uint8_t>(priority << 4);
  reg(kNvicIser, 4u * static_cast<uint32_t>(irq / 32)) = 1u << (irq % 32);
}

}  // namespace turbot::target::g474
