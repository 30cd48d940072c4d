#include "stm32g474/system_clock.h"

#include "stm32g474/irq.h"
#include "stm32g474/registers.h"

namespace turbot::target::g474 {
namespace {

volatile uint32_t g_tick_count = 0;
volatile uint32_t g_tick_stamp = 0;

void wait_set(uint32_t base, uint32_t offset, uint32_t mask) {
  while ((reg(base, offset) & mask) == 0) {
  }
}

}  // namespace

void system_clock_init() {
  // PWR_CR5.R1MODE = 0: range 1 boost, required above 150 MHz (RM0440 6.1.5).
  reg(kRcc, rcc::kApb1enr1) |= 1u << 28;  // PWREN
  reg(kPwr, 0x80) &= ~(1u << 8);
  // 4 wait states at 170 MHz (RM0440 table 9), prefetch and caches on: the
  // ART accelerator hides most of the wait states for loops and branches.
  reg(kFlashR, flash::kAcr) = 4u | flash::kAcrPrften | flash::kAcrIcen | flash::kAcrDcen;
  while ((reg(kFlashR, flash::kAcr) & 0xFu) != 4u) {
  }
  reg(kRcc, rcc::kCr) |= rcc::kCrHsion;
  wait_set(kRcc, rcc::kCr, rcc::kCrHsirdy);
  // PLLSRC = HSI16 (10), PLLM = /4 (value 3) -> 4 MHz, PLLN = 85 -> 340 MHz
  // VCO, PLLR = /2 (00) -> 170 MHz, R output enabled. PLLQ /4 (01) = 85 MHz
  // is left off: FDCAN takes PCLK1 (CCIPR.FDCANSEL = 10).
  reg(kRcc, rcc::kPllcfgr) = 0x2u | (3u << 4) | (85u << 8) | (1u << 24);
  reg(kRcc, rcc::kCr) |= rcc::kCrPllon;
  wait_set(kRcc, rcc::kCr, rcc::kCrPllrdy);
  // AHB /2 for the switch-over (RM0440 7.2.7: no step above 80 MHz at once),
  // switch SYSCLK to the PLL, wait for SWS, then AHB /1.
  uint32_t cfgr = reg(kRcc, rcc::kCfgr);
  cfgr = (cfgr & ~0xF3u) | (0x8u << 4) | 0x3u;
  reg(kRcc, rcc::kCfgr) = cfgr;
  while (((reg(kRcc, rcc::kCfgr) >> 2) & 0x3u) != 0x3u) {
  }
  for (volatile int i = 0; i < 200; ++i) {
  }  // >= 1 us at the intermediate 85 MHz HCLK
  reg(kRcc, rcc::kCfgr) &= ~(0xFu << 4);
}

void CycleClock::start() {
  reg(kDemcr, 0) |= 1u << 24;  // TRCENA: DWT on
  reg(kDwtCyccnt, 0) = 0;
  reg(kDwtCtrl, 0) |= 1u;  // CYCCNTENA
  last_ = 0;
  high_ = 0;
}

uint64_t CycleClock::cycles() {
  // Called from the loop only (never from an ISR), so no lock is needed.
  const uint32_t now = reg(kDwtCyccnt, 0);
  if (now < last_) high_ += 1ull << 32;
  last_ = now;
  return high_ | now;
}

uint64_t CycleClock::now_us() { return cycles() / (kSysclkHz / 1000000u); }

void tick_timer_start() {
  reg(kRcc, rcc::kApb1enr1) |= 1u << 4;  // TIM6EN
  reg(kTim6, tim::kPsc) = kSysclkHz / 1000000u - 1u;
  reg(kTim6, tim::kArr) = 999u;
  reg(kTim6, tim::kEgr) = 1u;  // UG: load PSC now
  reg(kTim6, tim::kSr) = 0;
  reg(kTim6, tim::kDier) = tim::kDierUie;
  nvic_enable(kIrqTim6Dac, kPrioTick);
  reg(kTim6, tim::kCr1) = tim::kCr1Cen;
}

uint32_t tick_count() { return g_tick_count; }
uint32_t tick_stamp_cycles() { return g_tick_stamp; }

void watchdog_start() {
  reg(kIwdg, iwdg::kKr) = iwdg::kKeyStart;
  reg(kIwdg, iwdg::kKr) = iwdg::kKeyUnlock;
  reg(kIwdg, iwdg::kPr) = 3u;     // /32: 1 kHz
  reg(kIwdg, iwdg::kRlr) = 100u;  // 100 ms
  reg(kIwdg, iwdg::kKr) = iwdg::kKeyReload;
}

void watchdog_kick() { reg(kIwdg, iwdg::kKr) = iwdg::kKeyReload; }

}  // namespace turbot::target::g474

extern "C" void TIM6_DAC_IRQHandler() {
  using namespace turbot::target::g474;
  reg(kTim6, tim::kSr) = 0;  // clear UIF
  g_tick_stamp = reg(kDwtCyccnt, 0);
  g_tick_count = g_tick_count + 1;
}
