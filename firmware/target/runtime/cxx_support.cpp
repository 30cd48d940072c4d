// The C and C++ runtime hooks a freestanding image needs, each ending in the
// board's fatal handler instead of pulling in newlib/libstdc++ code that
// prints through stdio (and so allocates): pure virtual calls, assert(),
// abort(), exit(), static-destructor registration, and the operator delete
// trap of the heap ban (target_no_heap.cmake).
#include <cstddef>
#include <cstdint>
#include <cstdio>

#include "runtime/runtime.h"

extern "C" {

// Static destructors are never run: firmware does not exit, and a test image
// ends through semihosting right after main(). Accepting the registration
// keeps newlib's atexit list (and its optional malloc) out of the image.
void* __dso_handle = nullptr;
int __aeabi_atexit(void*, void (*)(void*), void*) { return 0; }
int __cxa_atexit(void (*)(void*), void*, void*) { return 0; }
int atexit(void (*)()) { return 0; }

void __cxa_pure_virtual() { turbot_board_fatal("pure virtual call"); }

void __assert_func(const char* file, int line, const char* func, const char* expr) {
  std::printf("assertion failed: %s (%s:%d, %s)\n", expr, file, line, func ? func : "?");
  turbot_board_fatal("assert");
}

void abort() { turbot_board_fatal("abort"); }

void exit(int status) { turbot_board_exit(status); }
void _exit(int status) { turbot_board_exit(status); }

// The heap ban redirects every operator delete to these (-Wl,--wrap). A
// class with a virtual destructor (the hal:: interfaces) gets a "deleting
// destructor" that references operator delete even though nothing is ever
// allocated; that reference must link. A call from anywhere else is refused
// after the link by check_no_heap.py, so these traps are reachable only
// through a deleting destructor, which only a delete-expression calls.
#define TURBOT_DELETE_TRAP(sym) \
  void sym() { turbot_board_fatal("operator delete called (the core has no heap)"); }
TURBOT_DELETE_TRAP(__wrap__ZdlPv)
TURBOT_DELETE_TRAP(__wrap__ZdaPv)
TURBOT_DELETE_TRAP(__wrap__ZdlPvj)
TURBOT_DELETE_TRAP(__wrap__ZdaPvj)
TURBOT_DELETE_TRAP(__wrap__ZdlPvRKSt9nothrow_t)
TURBOT_DELETE_TRAP(__wrap__ZdaPvRKSt9nothrow_t)
TURBOT_DELETE_TRAP(__wrap__ZdlPvSt11align_val_t)
TURBOT_DELETE_TRAP(__wrap__ZdaPvSt11align_val_t)
TURBOT_DELETE_TRAP(__wrap__ZdlPvjSt11align_val_t)
TURBOT_DELETE_TRAP(__wrap__ZdaPvjSt11align_val_t)
TURBOT_DELETE_TRAP(__wrap__ZdlPvSt11align_val_tRKSt9nothrow_t)
TURBOT_DELETE_TRAP(__wrap__ZdaPvSt11align_val_tRKSt9nothrow_t)
#undef TURBOT_DELETE_TRAP
}
