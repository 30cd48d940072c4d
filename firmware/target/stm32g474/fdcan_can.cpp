#include "stm32g474/fdcan_can.h"

#include "stm32g474/irq.h"
#include "stm32g474/registers.h"
#include "turbot_can.h"

namespace turbot::target::g474 {
namespace {

using namespace fdcan;

inline volatile uint32_t& ram(uint32_t offset) { return reg(kSramCanBase, offset); }

// Identifier = (function << 6) | node_id (protocol/turbot.dbc): the node is
// the low six bits.
constexpr uint32_t kNodeMask = 0x3Fu;

// Standard filter element (RM0440 44.3.11): SFT[31:30], SFEC[29:27],
// SFID1[26:16], SFID2[10:0].
constexpr uint32_t std_filter(uint32_t type, uint32_t action, uint32_t id1, uint32_t id2) {
  return (type << 30) | (action << 27) | ((id1 & 0x7FFu) << 16) | (id2 & 0x7FFu);
}
constexpr uint32_t kSftDual = 0x1, kSftClassic = 0x2;
constexpr uint32_t kSfecFifo0 = 0x1, kSfecFifo1 = 0x2;

}  // namespace

void FdCan1::init(uint8_t node_id) {
  // Kernel clock = PCLK1 (170 MHz): CCIPR.FDCANSEL = 10; bus clock on.
  reg(kRcc, rcc::kCcipr) = (reg(kRcc, rcc::kCcipr) & ~(0x3u << 24)) | (0x2u << 24);
  reg(kRcc, rcc::kApb1enr1) |= 1u << 25;  // FDCANEN
  // (FDCAN1_RX/TX pins to their alternate function: board wiring, see
  // board_pins.h.)

  reg(kFdcan1, kCccr) |= kCccrInit;
  while ((reg(kFdcan1, kCccr) & kCccrInit) == 0) {
  }
  reg(kFdcan1, kCccr) |= kCccrCce;  // configuration change enable
  reg(kFdcanConfig, 0x00) = 0;      // CKDIV: kernel clock / 1

  // Nominal bit timing, 1 Mbit/s from 170 MHz: prescaler 10 -> 17 MHz,
  // 17 tq = sync 1 + TSEG1 14 + TSEG2 2 (sample point 88 %, CiA 301's
  // 87.5 % for 1 Mbit/s), SJW 2 tq. NBTP fields hold value - 1.
  reg(kFdcan1, kNbtp) = ((2u - 1u) << 25) | ((10u - 1u) << 16) | ((14u - 1u) << 8) | (2u - 1u);

  // Filters: #0 the broadcast ESTOP (identifier 0) to FIFO 1, #1 every
  // function addressed to node_id (mask on the node bits) to FIFO 0;
  // everything else, extended and remote frames rejected in hardware.
  ram(kRamStdFilters + 0) =
      std_filter(kSftDual, kSfecFifo1, TURBOT_CAN_ESTOP_FRAME_ID, TURBOT_CAN_ESTOP_FRAME_ID);
  ram(kRamStdFilters + 4) = std_filter(kSftClassic, kSfecFifo0, node_id, kNodeMask);
  // RXGFC: LSS = 2 filters, ANFS = ANFE = 10 (reject), RRFS = RRFE = 1.
  reg(kFdcan1, kRxgfc) = (2u << 16) | (0x2u << 4) | (0x2u << 2) | 0x3u;
  // TX buffers as a priority queue.
  reg(kFdcan1, kTxbc) = kTxbcTfqm;

  // Interrupts on line 0: new RX element (both FIFOs), RX element lost,
  // transmission complete (for all 3 buffers), error passive, bus-off,
  // protocol error in arbitration (error frames seen).
  reg(kFdcan1, kIe) = kIrRf0n | kIrRf0l | kIrRf1n | kIrRf1l | kIrTc | kIrEp | kIrBo | kIrPea;
  reg(kFdcan1, kIls) = 0;
  reg(kFdcan1, kIle) = 1u;     // EINT0
  reg(kFdcan1, 0x0DC) = 0x7u;  // TXBTIE: TC interrupt for buffers 0..2
  nvic_enable(kIrqFdcan1It0, kPrioFdcan);

  reg(kFdcan1, kCccr) &= ~(kCccrCce | kCccrInit);  // join the bus
}

bool FdCan1::send(const hal::CanFrame& frame) {
  if (frame.dlc > 8 || frame.id > 0x7FFu) return false;
  CriticalSection cs;
  if (bus_off_) return false;
  const uint16_t next = static_cast<uint16_t>((tx_head_ + 1) % kTxRing);
  if (next == tx_tail_) return false;  // full: dropped, the core counts it
  tx_[tx_head_] = frame;
  tx_head_ = next;
  pump_tx();
  return true;
}

void FdCan1::pump_tx() {
  while (tx_tail_ != tx_head_ && (reg(kFdcan1, kTxfqs) & kTxfqsTfqf) == 0) {
    const uint32_t put = (reg(kFdcan1, kTxfqs) >> 16) & 0x3u;  // TFQPI
    const uint32_t base = kRamTxBuffers + put * kRamElementBytes;
    const hal::CanFrame& f = tx_[tx_tail_];
    ram(base + 0) = (f.id & 0x7FFu) << 18;               // T0: standard id, data frame
    ram(base + 4) = static_cast<uint32_t>(f.dlc) << 16;  // T1: DLC, classic, no event
    uint32_t w0 = 0, w1 = 0;
    for (int i = 0; i < 4; ++i) w0 |= static_cast<uint32_t>(f.data[i]) << (8 * i);
    for (int i = 0; i < 4; ++i) w1 |= static_cast<uint32_t>(f.data[4 + i]) << (8 * i);
    ram(base + 8) = w0;
    ram(base + 12) = w1;
    reg(kFdcan1, kTxbar) = 1u << put;
    tx_tail_ = static_cast<uint16_t>((tx_tail_ + 1) % kTxRing);
  }
}

bool FdCan1::receive(hal::CanFrame& frame) {
  CriticalSection cs;
  if (rx_tail_ == rx_head_) return false;
  frame = rx_[rx_tail_];
  rx_tail_ = static_cast<uint16_t>((rx_tail_ + 1) % kRxRing);
  return true;
}

hal::CanEvent FdCan1::poll_event() {
  CriticalSection cs;
  if (bus_off_ && (reg(kFdcan1, kPsr) & kPsrBo) == 0) {
    bus_off_ = false;
    push_event(hal::CanEvent::kBusRecovered);
  }
  if (ev_tail_ == ev_head_) return hal::CanEvent::kNone;
  const hal::CanEvent e = events_[ev_tail_];
  ev_tail_ = static_cast<uint8_t>((ev_tail_ + 1) % kEventRing);
  return e;
}

void FdCan1::flush_tx() {
  // Stale motion must never reach the bus after an e-stop: drop the ring and
  // cancel every hardware buffer still pending (TXBCR <- TXBRP).
  CriticalSection cs;
  tx_tail_ = tx_head_;
  reg(kFdcan1, kTxbcr) = reg(kFdcan1, kTxbrp);
}

void FdCan1::push_event(hal::CanEvent e) {
  const uint8_t next = static_cast<uint8_t>((ev_head_ + 1) % kEventRing);
  if (next == ev_tail_) return;  // a burst of the same events: keep the oldest
  events_[ev_head_] = e;
  ev_head_ = next;
}

void FdCan1::drain_fifo(int fifo) {
  const uint32_t status_off = fifo == 0 ? kRxf0s : kRxf1s;
  const uint32_t ack_off = fifo == 0 ? kRxf0a : kRxf1a;
  const uint32_t ram_base = fifo == 0 ? kRamRxFifo0 : kRamRxFifo1;
  while ((reg(kFdcan1, status_off) & 0xFu) != 0) {                // FxFL fill level
    const uint32_t get = (reg(kFdcan1, status_off) >> 8) & 0x3u;  // FxGI
    const uint32_t base = ram_base + get * kRamElementBytes;
    hal::CanFrame f;
    f.id = (ram(base + 0) >> 18) & 0x7FFu;
    const uint32_t dlc = (ram(base + 4) >> 16) & 0xFu;
    f.dlc = static_cast<uint8_t>(dlc > 8 ? 8 : dlc);  // classic frames: DLC 9..15 mean 8
    const uint32_t w0 = ram(base + 8), w1 = ram(base + 12);
    for (int i = 0; i < 4; ++i) f.data[i] = static_cast<uint8_t>(w0 >> (8 * i));
    for (int i = 0; i < 4; ++i) f.data[4 + i] = static_cast<uint8_t>(w1 >> (8 * i));
    reg(kFdcan1, ack_off) = get;
    const uint16_t next = static_cast<uint16_t>((rx_head_ + 1) % kRxRing);
    if (next == rx_tail_) {
      rx_overflows_ = rx_overflows_ + 1;
      push_event(hal::CanEvent::kRxOverflow);
      continue;
    }
    rx_[rx_head_] = f;
    rx_head_ = next;
  }
}

void FdCan1::on_interrupt() {
  const uint32_t ir = reg(kFdcan1, kIr);
  reg(kFdcan1, kIr) = ir;  // write 1 to clear what we are about to handle
  // FIFO 1 first: it holds only the e-stop, which must not wait behind a
  // FIFO 0 backlog (the core scans every drained frame for it first anyway).
  drain_fifo(1);
  drain_fifo(0);
  if ((ir & (kIrRf0l | kIrRf1l)) != 0) push_event(hal::CanEvent::kRxOverflow);
  if ((ir & kIrPea) != 0) push_event(hal::CanEvent::kErrorFrame);
  if ((ir & kIrEp) != 0 && (reg(kFdcan1, kPsr) & kPsrEp) != 0) {
    push_event(hal::CanEvent::kErrorPassive);
  }
  if ((ir & kIrBo) != 0 && (reg(kFdcan1, kPsr) & kPsrBo) != 0) {
    bus_off_ = true;
    push_event(hal::CanEvent::kBusOff);
    tx_tail_ = tx_head_;  // nothing queued survives a bus-off
    // The controller entered INIT; clearing it starts the recovery sequence.
    reg(kFdcan1, kCccr) &= ~kCccrInit;
  }
  if ((ir & kIrTc) != 0) pump_tx();
}

}  // namespace turbot::target::g474
