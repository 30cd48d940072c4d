// hal::Encoders: ten incremental encoders, x4 quadrature decoding.
//
//   joints 0..6  TIM2, TIM5 (32-bit), TIM3, TIM4, TIM1, TIM8, TIM20 (16-bit)
//                in encoder mode 3 (SMCR.SMS = 0011: count on both edges of
//                TI1 and TI2), input filter 8 samples, ARR = max;
//   joint 7      LPTIM1 in encoder mode (CFGR.ENC = 1), 16-bit;
//   joints 8, 9  LS7366R 32-bit quadrature counters on SPI1 (the G474 has
//                no ninth encoder interface), read by a 5-byte READ_CNTR.
// 16-bit counters are extended to 32 bits in software: count() takes the
// signed difference since the previous read, valid while fewer than 32768
// counts pass between reads. The fastest joint (segment 3 at 9.4 mm/s,
// 13.7959:1, 400 lines x4) makes 341 counts per 1 ms tick, so reading every
// tick leaves a factor ~100 of margin.
#pragma once

#include <cstdint>

#include "hal/hal.h"

namespace turbot::target::g474 {

class QuadratureEncoders final : public hal::Encoders {
 public:
  void init();
  int32_t count(int joint) override;

 private:
  uint32_t read_raw(int joint);
  uint32_t last_raw_[hal::kJointCount] = {};
  int32_t accumulated_[hal::kJointCount] = {};
};

}  // namespace turbot::target::g474
