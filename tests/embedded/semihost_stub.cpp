// Host stand-in for firmware/target/runtime/semihosting.cpp (printf harness
// only): the console goes to the host's stdout.
#include <cstdio>
#include <cstdlib>

#include "runtime/semihosting.h"

namespace turbot::target::semihost {
void write_stdout(const char* text, size_t len) { std::fwrite(text, 1, len, stdout); }
void exit(int status) { std::exit(status); }
uint32_t clock_cs() { return 0; }
}  // namespace turbot::target::semihost
