// turbot-fw-g474: the actuation unit on an STM32G474 (firmware/target/README.md).
//
// One core::Unit, its HAL on the peripherals, and the 1 kHz loop: TIM6's
// update interrupt counts periods, the loop sleeps (WFI) until the count
// moves, runs Unit::tick(), kicks the watchdog. Lateness of each tick after
// its timer event and skipped periods go to UNIT_DIAG through LoopMonitor.
// Interrupts: FDCAN1 (priority 1) fills the CAN rings, TIM6 (priority 2)
// counts; nothing else runs in interrupt context and nothing allocates.
#include <cstdint>

#include "core/unit.h"
#include "runtime/runtime.h"
#include "stm32g474/board_pins.h"
#include "stm32g474/fdcan_can.h"
#include "stm32g474/flash_nvm.h"
#include "stm32g474/hrtim_motors.h"
#include "stm32g474/loop_monitor.h"
#include "stm32g474/pot_adc.h"
#include "stm32g474/quadrature_encoders.h"
#include "stm32g474/registers.h"
#include "stm32g474/system_clock.h"

using namespace turbot::target::g474;

namespace {

FdCan1 g_can;
CycleClock g_clock;
HrtimMotors g_motors;
QuadratureEncoders g_encoders;
PotAdc g_adc;
FlashNvm g_nvm;
turbot::core::Unit g_unit;
LoopMonitor g_monitor;

uint8_t read_node_id() {
  reg(kRcc, rcc::kAhb2enr) |= 1u << 3;  // GPIOD (inputs with pull-ups: board)
  const uint32_t idr = reg(kNodeIdPort, gpio::kIdr);
  const uint8_t id = static_cast<uint8_t>((~idr >> kNodeIdFirstPin) & 0x3Fu);
  return id == 0 ? 1 : id;
}

// Sleep until the tick count moves. Interrupts are masked around the test so
// an update that fires between the test and the WFI still wakes it (WFI
// wakes on a pending interrupt even with PRIMASK set).
uint32_t wait_for_tick(uint32_t seen) {
  for (;;) {
    __asm__ volatile("cpsid i" ::: "memory");
    const uint32_t now = tick_count();
    if (now != seen) {
      __asm__ volatile("cpsie i" ::: "memory");
      return now;
    }
    __asm__ volatile("wfi");
    __asm__ volatile("cpsie i" ::: "memory");
  }
}

}  // namespace

extern "C" void FDCAN1_IT0_IRQHandler() { g_can.on_interrupt(); }

int main() {
  system_clock_init();
  g_clock.start();
  g_motors.init();  // first: the bridges are held off from here on
  g_encoders.init();
  g_adc.init();
  const uint8_t node_id = read_node_id();
  g_can.init(node_id);

  turbot::hal::Hal hal;
  hal.can = &g_can;
  hal.clock = &g_clock;
  hal.motors = &g_motors;
  hal.encoders = &g_encoders;
  hal.adc = &g_adc;
  hal.nvm = &g_nvm;
  if (!g_unit.init(hal, node_id)) turbot_board_fatal("Unit::init refused the HAL");

  watchdog_start();
  tick_timer_start();
  constexpr uint32_t kCyclesPerUs = kSysclkHz / 1000000u;
  uint32_t seen = tick_count();
  for (;;) {
    const uint32_t now = wait_for_tick(seen);
    const uint32_t late_cycles = reg(kDwtCyccnt, 0) - tick_stamp_cycles();
    g_monitor.record(late_cycles / kCyclesPerUs, now - seen - 1u);
    seen = now;
    g_unit.tick();
    if (g_monitor.take_window()) g_unit.set_loop_stats(g_monitor.stats());
    watchdog_kick();
  }
}
