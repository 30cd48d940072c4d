#include "stm32g474/loop_monitor.h"

namespace turbot::target::g474 {

void LoopMonitor::record(uint32_t lateness_us, uint32_t missed) {
  stats_.missed_deadlines += missed;
  if (lateness_us > stats_.jitter_us_max) stats_.jitter_us_max = lateness_us;
  const int bin =
      lateness_us >= static_cast<uint32_t>(kBins - 1) ? kBins - 1 : static_cast<int>(lateness_us);
  ++bins_[bin];
  if (++in_window_ < kWindowTicks) return;
  // p99: the smallest lateness with at least 99 % of the window at or below.
  const int rank = (kWindowTicks * 99 + 99) / 100;
  int seen = 0;
  for (int b = 0; b < kBins; ++b) {
    seen += bins_[b];
    if (seen >= rank) {
      stats_.jitter_us_p99 = static_cast<uint32_t>(b);
      break;
    }
  }
  for (uint16_t& c : bins_) c = 0;
  in_window_ = 0;
  window_done_ = true;
}

bool LoopMonitor::take_window() {
  const bool done = window_done_;
  window_done_ = false;
  return done;
}

}  // namespace turbot::target::g474
