// Linux CAN error frames (linux/can/error.h) -> the HAL's bus events. Shared
// by the SocketCAN backend (the kernel's error frames) and the sim bus
// backend (the server sends the same classes and data bytes), so both report
// a bus-off, an error-passive controller or a corrupted frame the same way.
#pragma once

#include <cstdint>

#include "hal/hal.h"

namespace turbot::hal_linux {

// Up to this many events come out of one error frame (it may carry several
// classes at once, e.g. CRTL + PROT).
inline constexpr int kMaxEventsPerErrorFrame = 4;

// err_class: the can_id of the error frame without CAN_ERR_FLAG; data: its 8
// bytes. Writes the events in the order the core should see them (bus-off and
// restart first) and returns how many. Classes that are not faults (lost
// arbitration, the error-counter report) give no event.
int map_error_frame(uint32_t err_class, const uint8_t data[8],
                    hal::CanEvent out[kMaxEventsPerErrorFrame]);

}  // namespace turbot::hal_linux
