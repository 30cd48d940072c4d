#include "app/realtime.h"

#include <sched.h>
#include <sys/mman.h>

#include <cerrno>
#include <cstdio>
#include <cstring>

namespace turbot::app {
namespace {

// Touch this much stack now so the tick never faults a stack page in.
constexpr int kStackPrefaultBytes = 256 * 1024;

// noinline: the frame must really be this big, and below the loop's frames.
__attribute__((noinline)) unsigned prefault_stack() {
  volatile unsigned char stack[kStackPrefaultBytes];
  unsigned sum = 0;
  for (int i = 0; i < kStackPrefaultBytes; i += 4096) {
    stack[i] = static_cast<unsigned char>(i);
    sum += stack[i];
  }
  return sum;
}

}  // namespace

RealtimeStatus setup_realtime(bool lock_memory, int fifo_priority) {
  RealtimeStatus st;
  if (lock_memory) {
    if (mlockall(MCL_CURRENT | MCL_FUTURE) == 0) {
      st.memory_locked = true;
      (void)prefault_stack();
    } else {
      std::fprintf(stderr,
                   "turbot-fw: warning: mlockall failed (%s): page faults may add jitter "
                   "(raise RLIMIT_MEMLOCK or run with CAP_IPC_LOCK)\n",
                   std::strerror(errno));
    }
  }
  if (fifo_priority > 0) {
    sched_param sp{};
    sp.sched_priority = fifo_priority;
    if (sched_setscheduler(0, SCHED_FIFO, &sp) == 0) {
      st.fifo = true;
      st.priority = fifo_priority;
    } else {
      std::fprintf(stderr,
                   "turbot-fw: warning: SCHED_FIFO %d not permitted (%s): running SCHED_OTHER, "
                   "expect more jitter\n",
                   fifo_priority, std::strerror(errno));
    }
  }
  return st;
}

}  // namespace turbot::app
