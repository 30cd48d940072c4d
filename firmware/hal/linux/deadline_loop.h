// The 1 kHz schedule: absolute deadlines on CLOCK_MONOTONIC
// (clock_nanosleep TIMER_ABSTIME), so the period does not drift with the tick's
// own run time and a late wake-up does not push the later deadlines back.
//
// A tick that starts after the next deadline has already passed missed its
// slot: it is counted, the deadlines it overran are skipped and the loop
// resumes on the grid (no catch-up burst of back-to-back ticks, which would
// feed the plant and the bus a burst no real controller produces).
#pragma once

#include <csignal>
#include <cstdint>

namespace turbot::hal_linux {

struct TickTiming {
  uint64_t deadline_us = 0;  // the deadline this tick was scheduled for
  uint64_t wake_us = 0;      // when it actually started
  uint32_t lateness_us = 0;  // wake - deadline (the jitter)
  bool missed = false;       // started after the following deadline
  uint32_t skipped = 0;      // deadlines passed over because of it
  uint32_t periods = 1;      // periods since the previous tick's deadline
};

class DeadlineLoop {
 public:
  explicit DeadlineLoop(uint32_t period_us) : period_us_(period_us) {}

  // The first deadline is one period from now.
  void start();
  // Sleeps until the next deadline. Returns false if a signal interrupted the
  // sleep and *stop is set (the caller exits); otherwise fills t.
  bool wait(TickTiming& t, const volatile std::sig_atomic_t* stop);

  uint32_t period_us() const { return period_us_; }
  uint64_t ticks() const { return ticks_; }
  uint64_t missed() const { return missed_; }
  uint64_t skipped() const { return skipped_; }

 private:
  uint32_t period_us_;
  uint64_t next_ns_ = 0;
  uint64_t prev_ns_ = 0;
  uint64_t ticks_ = 0;
  uint64_t missed_ = 0;
  uint64_t skipped_ = 0;
};

}  // namespace turbot::hal_linux
