// hal::Motors on HRTIM1: ten H-bridges in PWM + direction mode at 20 kHz.
//
// HRTIM timer units A..E run continuously at fHRTIM = 170 MHz (CKPSC = 101,
// no DLL needed), period PER = 8500 counts = 20 kHz (above hearing, 13-bit
// duty). Output x1 is set on the period event and reset on CMP1, output x2
// set on period and reset on CMP2: independent duties per bridge with one
// shared period per unit. Compare registers are preloaded (PREEN) so a new
// duty takes effect at the next period, never mid-pulse.
//
// Safety: enable(false) disables all ten outputs in HRTIM (ODISR, outputs to
// their idle level) and drops the gate-driver enable pin; the hardware
// e-stop chain is also wired to HRTIM fault input FLT1, which forces the
// outputs inactive within nanoseconds without any software.
#pragma once

#include <cstdint>

#include "hal/hal.h"

namespace turbot::target::g474 {

class HrtimMotors final : public hal::Motors {
 public:
  static constexpr uint32_t kPeriodCounts = 8500;  // 170 MHz / 20 kHz

  void init();
  void set_duty(int joint, float duty) override;
  void enable(bool on) override;

  // Duties refused because they were not finite or outside [-1, 1] (the
  // bridge is set to 0 instead). The core never sends one; counted so that a
  // bring-up test can see it did not.
  uint32_t rejected_duties() const { return rejected_; }

 private:
  bool enabled_ = false;
  uint32_t rejected_ = 0;
};

}  // namespace turbot::target::g474
