// Deliberately bad: each CANARY_<KIND> makes one heap call the Cortex-M4F
// images must refuse to link (firmware/target/CMakeLists.txt, m4/heap_canary_*
// ctests). CANARY_CLEAN makes none and must link, so a failing canary fails
// because of the ban and not because the harness itself is broken. The call
// sits beside a real core call (the PID) so the object looks like firmware.
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <new>

#include "core/pid.h"

extern "C" char* strdup(const char*);

namespace {
// Volatile so the optimiser cannot prove the allocation unused and drop it.
volatile int g_size = 16;
void* volatile g_sink = nullptr;
}  // namespace

int main() {
  turbot::core::Pid pid;
  g_sink = &pid;
#if defined(CANARY_MALLOC)
  g_sink = std::malloc(static_cast<size_t>(g_size));
#elif defined(CANARY_CALLOC)
  g_sink = std::calloc(static_cast<size_t>(g_size), 4);
#elif defined(CANARY_REALLOC)
  g_sink = std::realloc(g_sink, static_cast<size_t>(g_size));
#elif defined(CANARY_FREE)
  std::free(g_sink);
#elif defined(CANARY_NEW)
  g_sink = new int(g_size);
#elif defined(CANARY_NEW_ARRAY)
  g_sink = new int[static_cast<size_t>(g_size)];
#elif defined(CANARY_NEW_NOTHROW)
  g_sink = new (std::nothrow) int(g_size);
#elif defined(CANARY_DELETE)
  delete static_cast<int*>(g_sink);
#elif defined(CANARY_STRDUP)
  g_sink = strdup("turbot");  // declared below: -std=c++17 hides POSIX names
#elif defined(CANARY_CLEAN)
  // Nothing allocated: this one must link.
#else
#error "define one CANARY_<KIND>"
#endif
  std::printf("heap canary linked: %p\n", g_sink);
  return 0;
}
