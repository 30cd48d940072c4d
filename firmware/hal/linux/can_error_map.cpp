#include "hal/linux/can_error_map.h"

#include <linux/can/error.h>

namespace turbot::hal_linux {

int map_error_frame(uint32_t err_class, const uint8_t data[8],
                    hal::CanEvent out[kMaxEventsPerErrorFrame]) {
  int n = 0;
  auto add = [&](hal::CanEvent ev) {
    for (int i = 0; i < n; ++i) {
      if (out[i] == ev) return;
    }
    if (n < kMaxEventsPerErrorFrame) out[n++] = ev;
  };
  if (err_class & CAN_ERR_BUSOFF) add(hal::CanEvent::kBusOff);
  if (err_class & CAN_ERR_RESTARTED) add(hal::CanEvent::kBusRecovered);
  if (err_class & CAN_ERR_CRTL) {
    const uint8_t crtl = data[1];
    if (crtl & (CAN_ERR_CRTL_RX_PASSIVE | CAN_ERR_CRTL_TX_PASSIVE)) {
      add(hal::CanEvent::kErrorPassive);
    }
    if (crtl & (CAN_ERR_CRTL_RX_OVERFLOW | CAN_ERR_CRTL_TX_OVERFLOW)) {
      add(hal::CanEvent::kRxOverflow);
    }
    // Warning levels and the return to error-active are states, not faults:
    // the core counts faults, so they give no event.
  }
  // A protocol violation, a bus error, a missing ACK, a transmit timeout or
  // a transceiver problem: a frame was destroyed on the wire.
  if (err_class &
      (CAN_ERR_PROT | CAN_ERR_BUSERROR | CAN_ERR_ACK | CAN_ERR_TX_TIMEOUT | CAN_ERR_TRX)) {
    add(hal::CanEvent::kErrorFrame);
  }
  return n;
}

}  // namespace turbot::hal_linux
