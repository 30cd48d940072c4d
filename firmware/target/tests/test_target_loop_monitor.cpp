// LoopMonitor: the G474 loop's lateness statistics for UNIT_DIAG.
#include "check.h"
#include "stm32g474/loop_monitor.h"

namespace {

using turbot::target::g474::LoopMonitor;

void test_p99_boundary() {
  // 990 of 1000 ticks at 3 us, 10 at 50 us: the 990th smallest is 3.
  LoopMonitor m;
  for (int i = 0; i < 990; ++i) m.record(3, 0);
  for (int i = 0; i < 10; ++i) m.record(50, 0);
  CHECK(m.take_window());
  CHECK_EQ(m.stats().jitter_us_p99, 3u);
  CHECK_EQ(m.stats().jitter_us_max, 50u);
  // One more late tick in the next window moves the 990th value to 50.
  for (int i = 0; i < 989; ++i) m.record(3, 0);
  for (int i = 0; i < 11; ++i) m.record(50, 0);
  CHECK(m.take_window());
  CHECK_EQ(m.stats().jitter_us_p99, 50u);
}

void test_window_and_missed() {
  LoopMonitor m;
  for (int i = 0; i < 999; ++i) m.record(static_cast<uint32_t>(i % 10), i == 500 ? 2u : 0u);
  CHECK(!m.take_window());  // 999 ticks: not complete
  m.record(0, 1);
  CHECK(m.take_window());
  CHECK(!m.take_window());  // reported once
  CHECK_EQ(m.stats().missed_deadlines, 3u);
  CHECK_EQ(m.stats().jitter_us_p99, 9u);
}

void test_beyond_the_histogram() {
  // A 1 ms stall: max keeps the exact figure, p99 saturates at the last bin.
  LoopMonitor m;
  for (int i = 0; i < 1000; ++i) m.record(1000, 0);
  CHECK(m.take_window());
  CHECK_EQ(m.stats().jitter_us_max, 1000u);
  CHECK_EQ(m.stats().jitter_us_p99, static_cast<uint32_t>(LoopMonitor::kBins - 1));
}

}  // namespace

int main() {
  test_p99_boundary();
  test_window_and_missed();
  test_beyond_the_histogram();
  return check::finish("test_target_loop_monitor");
}
