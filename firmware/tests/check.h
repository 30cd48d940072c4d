// A minimal test harness: no heap, no exceptions, no OS beyond printf, so the
// same test files run on the host and on the Cortex-M4F under semihosting.
// Each test binary prints "N passed, N failed" and exits non-zero on failure.
#pragma once

#include <cmath>
#include <cstdio>

namespace check {

struct Counts {
  int passed = 0;
  int failed = 0;
};

inline Counts& counts() {
  static Counts c;
  return c;
}

inline void record(bool ok, const char* file, int line, const char* what) {
  if (ok) {
    ++counts().passed;
  } else {
    ++counts().failed;
    std::printf("FAIL %s:%d: %s\n", file, line, what);
  }
}

inline int finish(const char* suite) {
  std::printf("%s: %d passed, %d failed\n", suite, counts().passed, counts().failed);
  return counts().failed == 0 ? 0 : 1;
}

}  // namespace check

#define CHECK(cond) ::check::record(static_cast<bool>(cond), __FILE__, __LINE__, #cond)

#define CHECK_EQ(a, b)                                                    \
  do {                                                                    \
    const auto check_a_ = (a);                                            \
    const auto check_b_ = (b);                                            \
    const bool check_ok_ = check_a_ == check_b_;                          \
    ::check::record(check_ok_, __FILE__, __LINE__, #a " == " #b);         \
    if (!check_ok_)                                                       \
      std::printf("    %lld != %lld\n", static_cast<long long>(check_a_), \
                  static_cast<long long>(check_b_));                      \
  } while (0)

#define CHECK_NEAR(a, b, tol)                                                                     \
  do {                                                                                            \
    const double check_a_ = static_cast<double>(a);                                               \
    const double check_b_ = static_cast<double>(b);                                               \
    const bool check_ok_ = std::fabs(check_a_ - check_b_) <= static_cast<double>(tol);            \
    ::check::record(check_ok_, __FILE__, __LINE__, #a " ~= " #b);                                 \
    if (!check_ok_)                                                                               \
      std::printf("    %.9g vs %.9g (tol %.3g)\n", check_a_, check_b_, static_cast<double>(tol)); \
  } while (0)
