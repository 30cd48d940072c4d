// What turbot-fw reports at exit (--stats-json and the summary line).
#pragma once

#include <cstdint>

#include "app/realtime.h"
#include "core/unit.h"
#include "hal/linux/linux_can.h"
#include "hal/linux/loop_stats.h"

namespace turbot::app {

struct RunStats {
  int node_id = 1;
  const char* bus = "";
  const char* exit_reason = "";
  double duration_s = 0.0;
  uint64_t ticks = 0;
  uint64_t missed_deadlines = 0;   // ticks that started after the next deadline
  uint64_t skipped_periods = 0;    // deadlines passed over because of them
  hal_linux::Histogram lateness;   // wake-up lateness (jitter), us
  hal_linux::Histogram tick_time;  // service + tick + flush, us
  RealtimeStatus realtime;
  int state_at_stop = 0;         // core::NodeState when the loop ended
  bool powered_at_stop = false;  // drives on when the loop ended...
  bool powered_at_exit = false;  // ...and after Unit::shutdown()
};

// Writes the statistics as JSON; false (errno set) if the file cannot be written.
bool write_stats_json(const char* path, const RunStats& run, const hal_linux::LinuxCan& can,
                      const core::Unit& unit);

}  // namespace turbot::app
