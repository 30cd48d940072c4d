// Host harness for firmware/target/runtime/tiny_printf.cpp (test_m4_printf.py):
// compiled with the target formatter's entry points renamed (-Dsnprintf=
// tiny_snprintf, ...), it reads "kind<TAB>format<TAB>value" lines and prints
// what the target formatter makes of each, one line per case.
#include <cstdio>
#include <cstdlib>
#include <cstring>

extern "C" int tiny_snprintf(char* buf, size_t cap, const char* fmt, ...);

int main() {
  char line[512];
  while (std::fgets(line, sizeof line, stdin) != nullptr) {
    line[std::strcspn(line, "\n")] = '\0';
    char* kind = line;
    char* fmt = std::strchr(kind, '\t');
    if (fmt == nullptr) return 2;
    *fmt++ = '\0';
    char* value = std::strchr(fmt, '\t');
    if (value == nullptr) return 2;
    *value++ = '\0';
    char out[256];
    if (kind[0] == 'f') {
      tiny_snprintf(out, sizeof out, fmt, std::strtod(value, nullptr));
    } else if (kind[0] == 'i') {
      tiny_snprintf(out, sizeof out, fmt, std::strtoll(value, nullptr, 10));
    } else if (kind[0] == 'u') {
      tiny_snprintf(out, sizeof out, fmt, std::strtoull(value, nullptr, 10));
    } else {
      tiny_snprintf(out, sizeof out, fmt, value);
    }
    std::printf("%s\n", out);
  }
  return 0;
}
