// hal::Adc: the ten joint potentiometers on ADC1 and ADC2 (five each).
//
// Each ADC converts its five channels as a regular sequence in continuous
// mode with hardware oversampling (CFGR2: ROVSE, OVSR = 16x, OVSS = 4-bit
// shift: the mean of 16 conversions, still 12-bit right-aligned as the
// profile's pot_adc_bits = 12 and the core's units.h expect). DMA1 channels
// 1 and 2 copy every result into a circular buffer, so pot_raw() is a load:
// no conversion is started or waited for in the tick.
//
// Timing: ADC clock = HCLK / 4 = 42.5 MHz; sampling 247.5 cycles (pots are
// high-impedance sources) + 12.5 = 260 cycles = 6.1 us per conversion, x16
// = 98 us per channel, 490 us per sequence: every 1 ms tick sees about two
// new averaged values per pot. Homing averages ~2000 of them on top.
#pragma once

#include <cstdint>

#include "hal/hal.h"

namespace turbot::target::g474 {

class PotAdc final : public hal::Adc {
 public:
  void init();
  uint16_t pot_raw(int joint) override;

 private:
  // [adc][rank] as DMA writes it; volatile: the DMA changes it behind the
  // CPU's back.
  volatile uint16_t samples_[2][5] = {};
};

}  // namespace turbot::target::g474
