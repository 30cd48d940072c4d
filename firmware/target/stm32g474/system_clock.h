// Clock tree and time base of the G474 board:
//   HSI16 -> PLL (M=4, N=85, R=2) -> SYSCLK = HCLK = PCLK1 = PCLK2 = 170 MHz
// (range 1 boost mode, 4 flash wait states, ART prefetch + I/D caches on);
// the Clock HAL counts CPU cycles with the DWT cycle counter.
#pragma once

#include <cstdint>

#include "hal/hal.h"

namespace turbot::target::g474 {

inline constexpr uint32_t kSysclkHz = 170000000u;

// Bring the clock tree up as above (from reset: HSI16, 0 wait states).
void system_clock_init();

// hal::Clock on DWT_CYCCNT: 32 bits at 170 MHz wrap every 25.3 s, extended to
// 64 bits on every call (the tick calls it each millisecond).
class CycleClock final : public hal::Clock {
 public:
  void start();
  uint64_t now_us() override;
  uint64_t cycles();

 private:
  uint32_t last_ = 0;
  uint64_t high_ = 0;
};

// TIM6 as the 1 kHz tick: PSC = 169 (1 MHz), ARR = 999, update interrupt.
// The interrupt counts periods; main waits for the count to change, so the
// period comes from the hardware timer (absolute, no drift) and a late tick
// is seen as a skipped count (a missed deadline).
void tick_timer_start();
uint32_t tick_count();
// DWT cycle stamp of the latest TIM6 update (for jitter: start - stamp).
uint32_t tick_stamp_cycles();

// Independent watchdog: LSI 32 kHz / 32 = 1 kHz count, reload 100 ms. Long
// enough for a parameter SAVE (two 22 ms page erases of the store's slot),
// short enough that a hung loop leaves the drives (pulled down) off soon.
void watchdog_start();
void watchdog_kick();

}  // namespace turbot::target::g474
