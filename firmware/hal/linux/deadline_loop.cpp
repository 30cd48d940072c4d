#include "hal/linux/deadline_loop.h"

#include <time.h>

#include <cerrno>

namespace turbot::hal_linux {
namespace {

uint64_t now_ns() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<uint64_t>(ts.tv_sec) * 1000000000u + static_cast<uint64_t>(ts.tv_nsec);
}

}  // namespace

void DeadlineLoop::start() {
  prev_ns_ = now_ns();
  next_ns_ = prev_ns_ + static_cast<uint64_t>(period_us_) * 1000u;
}

bool DeadlineLoop::wait(TickTiming& t, const volatile std::sig_atomic_t* stop) {
  timespec ts{};
  ts.tv_sec = static_cast<time_t>(next_ns_ / 1000000000u);
  ts.tv_nsec = static_cast<long>(next_ns_ % 1000000000u);
  for (;;) {
    const int rc = clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr);
    if (rc == 0) break;
    if (rc == EINTR && stop != nullptr && *stop) return false;
    // EINTR without a stop request: sleep on to the same deadline.
  }
  const uint64_t wake = now_ns();
  const uint64_t period = static_cast<uint64_t>(period_us_) * 1000u;
  const uint64_t late = wake > next_ns_ ? wake - next_ns_ : 0;
  t.deadline_us = next_ns_ / 1000u;
  t.wake_us = wake / 1000u;
  t.lateness_us = static_cast<uint32_t>(late / 1000u > 0xFFFFFFFFu ? 0xFFFFFFFFu : late / 1000u);
  t.periods = static_cast<uint32_t>((next_ns_ - prev_ns_ + period / 2) / period);
  t.skipped = static_cast<uint32_t>(late / period);
  t.missed = t.skipped > 0;
  ++ticks_;
  if (t.missed) {
    ++missed_;
    skipped_ += t.skipped;
  }
  prev_ns_ = next_ns_;
  // The next deadline is the first one on the grid after this wake-up.
  next_ns_ += (static_cast<uint64_t>(t.skipped) + 1) * period;
  return true;
}

}  // namespace turbot::hal_linux
