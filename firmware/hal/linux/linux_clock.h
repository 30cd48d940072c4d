// CLOCK_MONOTONIC behind hal::Clock, for the Linux process.
#pragma once

#include <time.h>

#include <cstdint>

#include "hal/hal.h"

namespace turbot::hal_linux {

class MonotonicClock final : public hal::Clock {
 public:
  uint64_t now_us() override {
    timespec ts{};
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return static_cast<uint64_t>(ts.tv_sec) * 1000000u + static_cast<uint64_t>(ts.tv_nsec) / 1000u;
  }
};

}  // namespace turbot::hal_linux
