// Real-time set-up of the process: lock memory (no page fault in the tick),
// pre-fault the stack, ask for SCHED_FIFO. Each step that the system refuses
// prints one clear warning line and the process runs on without it.
#pragma once

namespace turbot::app {

struct RealtimeStatus {
  bool memory_locked = false;
  bool fifo = false;
  int priority = 0;
};

RealtimeStatus setup_realtime(bool lock_memory, int fifo_priority);

}  // namespace turbot::app
