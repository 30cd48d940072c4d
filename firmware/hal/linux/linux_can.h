// What the two Linux CAN backends (SocketCAN, the sim bus) share: bounded
// queues between the core and the OS, bus events, counters, and the node
// filter. The core only ever touches the queues (hal::Can); the process loop
// moves bytes with service() before each tick and flush() after it, so a tick
// never blocks and makes no system call through the HAL.
//
// TX is deliberately short (kTxCapacity): a frame the OS has accepted cannot
// be recalled (SocketCAN has no way to pull a frame back out of the kernel's
// queue, nor TCP out of the socket buffer), so the only frames an e-stop can
// still drop with flush_tx() are the ones waiting here. Keeping the queue
// short bounds what could go out after an e-stop and makes backpressure
// visible at once (send() returns false and the core counts it).
#pragma once

#include <cstddef>
#include <cstdint>

#include "hal/hal.h"

namespace turbot::hal_linux {

// Fixed-capacity FIFO, no allocation.
template <typename T, size_t N>
class Ring {
 public:
  bool push(const T& v) {
    if (count_ == N) return false;
    buf_[(head_ + count_) % N] = v;
    ++count_;
    return true;
  }
  bool pop(T& v) {
    if (count_ == 0) return false;
    v = buf_[head_];
    head_ = (head_ + 1) % N;
    --count_;
    return true;
  }
  const T& front() const { return buf_[head_]; }
  void drop_front() {
    head_ = (head_ + 1) % N;
    --count_;
  }
  void clear() { head_ = count_ = 0; }
  size_t size() const { return count_; }
  bool empty() const { return count_ == 0; }
  bool full() const { return count_ == N; }
  static constexpr size_t capacity() { return N; }

 private:
  T buf_[N] = {};
  size_t head_ = 0;
  size_t count_ = 0;
};

struct CanCounters {
  uint64_t rx_frames = 0;     // queued for the core
  uint64_t rx_filtered = 0;   // not addressed to this node (the sim bus filters here)
  uint64_t rx_overflow = 0;   // lost: the core's RX queue was full
  uint64_t rx_malformed = 0;  // sim bus lines that did not parse
  uint64_t tx_frames = 0;     // handed to the OS
  uint64_t tx_refused = 0;    // send() refused: queue full, off the bus or bus-off
  uint64_t tx_flushed = 0;    // dropped by flush_tx() (e-stop)
  uint64_t error_frames = 0;  // error frames seen (any class)
  uint64_t bus_off = 0;       // kBusOff events (controller bus-off, link lost)
  uint64_t recovered = 0;     // kBusRecovered events
  uint64_t events_lost = 0;   // events dropped because the event queue was full
};

class LinuxCan : public hal::Can {
 public:
  // ~9 frames arrive per ms at most at 1 Mbit/s; the core drains up to 128
  // per tick. 256 rides out a late tick of ~25 ms at full load.
  static constexpr size_t kRxCapacity = 256;
  // The core sends ~3 frames per tick at the default rates.
  static constexpr size_t kTxCapacity = 16;
  static constexpr size_t kEventCapacity = 32;
  // Reconnect / reopen attempts while the bus is gone.
  static constexpr uint64_t kRetryPeriodUs = 100000;

  explicit LinuxCan(uint8_t node_id) : node_id_(node_id) {}
  ~LinuxCan() override = default;
  LinuxCan(const LinuxCan&) = delete;
  LinuxCan& operator=(const LinuxCan&) = delete;

  // hal::Can, for the core.
  bool send(const hal::CanFrame& frame) override;
  bool receive(hal::CanFrame& frame) override;
  hal::CanEvent poll_event() override;
  void flush_tx() override;

  // For the process loop: read what arrived (and retry a lost bus when due)...
  virtual void service(uint64_t now_us) = 0;
  // ...and write out what the tick queued.
  virtual void flush(uint64_t now_us) = 0;
  // True while frames can flow (connected / interface up and not bus-off).
  virtual bool online() const = 0;
  virtual const char* describe() const = 0;

  const CanCounters& counters() const { return counters_; }
  size_t tx_queued() const { return tx_.size(); }
  size_t rx_queued() const { return rx_.size(); }

  // Frames for this node: identifier low 6 bits = node id (every function
  // code, including ESTOP addressed to this node), and id 0 (ESTOP to all).
  bool for_this_node(uint32_t id) const { return id == 0 || (id & 0x3Fu) == node_id_; }

 protected:
  void deliver(const hal::CanFrame& frame);
  void report(hal::CanEvent event);
  // Going off the bus drops the TX queue: nothing queued before a bus-off or
  // a lost link may go out after it.
  void set_tx_enabled(bool on);
  bool tx_enabled() const { return tx_enabled_; }
  // One error frame (SocketCAN error class + data, as both backends receive
  // it): counted, mapped to bus events, bus-off/recovery gate TX, reported.
  void apply_error_frame(uint32_t err_class, const uint8_t data[8]);

  uint8_t node_id_;
  bool bus_off_ = false;  // error class bus-off seen, until recovered or reconnected
  CanCounters counters_;
  Ring<hal::CanFrame, kTxCapacity> tx_;

 private:
  Ring<hal::CanFrame, kRxCapacity> rx_;
  Ring<hal::CanEvent, kEventCapacity> events_;
  bool tx_enabled_ = false;
  bool rx_overflowing_ = false;
};

}  // namespace turbot::hal_linux
