// hal::Can on FDCAN1 in classic CAN mode, 1 Mbit/s.
//
// The controller's message RAM holds only 3 RX elements per FIFO and 3 TX
// buffers, fewer than the ~8 frames that can arrive in one 1 ms tick, so
// both directions go through software rings:
//   RX: the FDCAN1_IT0 interrupt (priority above the tick) moves every new
//       element from FIFO 1 (the e-stop filter) and FIFO 0 (frames for this
//       node) into a 64-frame ring; receive() pops it in arrival order.
//   TX: send() appends to a 32-frame ring and tops the hardware queue up;
//       the transmission-complete interrupt tops it up again. Queue mode
//       (TXBC.TFQM = 1) sends the lowest identifier first, like the bus.
// Bus events (error passive, bus-off, lost RX frames) are queued the same
// way; bus-off recovery is started in the ISR (CCCR.INIT cleared, 128 x 11
// recessive bits) and reported as kBusRecovered when PSR.BO clears.
#pragma once

#include <cstdint>

#include "hal/hal.h"

namespace turbot::target::g474 {

class FdCan1 final : public hal::Can {
 public:
  static constexpr int kRxRing = 64;
  static constexpr int kTxRing = 32;
  static constexpr int kEventRing = 8;

  // Bit timing, filters for node_id and the broadcast ESTOP, interrupts.
  void init(uint8_t node_id);

  bool send(const hal::CanFrame& frame) override;
  bool receive(hal::CanFrame& frame) override;
  hal::CanEvent poll_event() override;
  void flush_tx() override;

  // FDCAN1_IT0 body (the vector calls it).
  void on_interrupt();

  uint32_t rx_ring_overflows() const { return rx_overflows_; }

 private:
  void pump_tx();  // ring -> free hardware TX buffers; IRQs masked by caller
  void drain_fifo(int fifo);
  void push_event(hal::CanEvent e);

  hal::CanFrame rx_[kRxRing];
  hal::CanFrame tx_[kTxRing];
  hal::CanEvent events_[kEventRing] = {};
  volatile uint16_t rx_head_ = 0, rx_tail_ = 0;
  uint16_t tx_head_ = 0, tx_tail_ = 0;
  volatile uint8_t ev_head_ = 0, ev_tail_ = 0;
  volatile bool bus_off_ = false;
  volatile uint32_t rx_overflows_ = 0;
};

}  // namespace turbot::target::g474
