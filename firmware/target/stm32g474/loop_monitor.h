// Real-time statistics of the 1 kHz loop for UNIT_DIAG (core::LoopStats):
// how late each tick started after its timer event (1 us bins), the worst
// ever, the 99th percentile of the last complete window of 1000 ticks, and
// the periods that passed without a tick (missed deadlines). Register-free:
// the board feeds it DWT-measured latenesses; tested on QEMU.
#pragma once

#include <cstdint>

#include "core/unit.h"

namespace turbot::target::g474 {

class LoopMonitor {
 public:
  static constexpr int kBins = 128;  // 0..126 us, last bin = 127 us or more
  static constexpr int kWindowTicks = 1000;

  // lateness_us: tick start - timer event; missed: timer periods skipped
  // since the previous tick (0 when on time).
  void record(uint32_t lateness_us, uint32_t missed);

  // True once per completed window (then stats() has a fresh p99).
  bool take_window();

  core::LoopStats stats() const { return stats_; }

 private:
  uint16_t bins_[kBins] = {};
  int in_window_ = 0;
  bool window_done_ = false;
  core::LoopStats stats_;
};

}  // namespace turbot::target::g474
