// HAL backends for software-in-the-loop runs: the plant behind motors,
// encoders and ADC; RAM or a file behind the NVM; a hand-advanced clock; frame
// queues behind CAN. Host code (sim/ is not core): the heap is used at
// construction only, never per tick.
#pragma once

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <vector>

#include "hal/hal.h"
#include "sim/plant.h"

namespace turbot::sim {

// Motors, encoders and pots of the Plant, as the core sees real hardware.
class PlantHal : public hal::Motors, public hal::Encoders, public hal::Adc {
 public:
  explicit PlantHal(Plant& plant) : plant_(plant) {}

  void set_duty(int joint, float duty) override;
  void enable(bool on) override;
  int32_t count(int joint) override;
  uint16_t pot_raw(int joint) override;

  // Last duty written per joint (what the core commanded, before the plant's
  // own saturation) and the enable state, for tests.
  float duty(int joint) const;
  bool enabled() const { return plant_.enabled(); }
  Plant& plant() { return plant_; }

 private:
  Plant& plant_;
  float duty_[kJointCount] = {};
};

// Flash-like NVM in RAM: erase sets bytes to 0xFF, write programs bytes (AND
// into the cell, as NOR flash only clears bits). cut_after(n) simulates a power
// loss: the next n bytes of erase or write (counted byte by byte, in call order)
// still happen, everything after them is dropped and the calls report false,
// until cut_after(-1) restores power.
class RamNvm : public hal::Nvm {
 public:
  explicit RamNvm(size_t bytes) : mem_(bytes, 0xFF) {}

  size_t size() const override { return mem_.size(); }
  bool read(size_t offset, void* dst, size_t len) override;
  bool erase(size_t offset, size_t len) override;
  bool write(size_t offset, const void* src, size_t len) override;

  void cut_after(long bytes_written);
  bool power_cut() const { return budget_ == 0; }      // a cut is in force and exhausted
  uint64_t bytes_touched() const { return touched_; }  // erased + programmed bytes, ever
  // Direct access for corruption tests.
  uint8_t* data() { return mem_.data(); }
  void fill(uint8_t value);

 private:
  bool take_byte();  // false once the cut budget is spent
  std::vector<uint8_t> mem_;
  long budget_ = -1;  // -1 = no cut armed
  uint64_t touched_ = 0;
};

// NVM backed by a file, for the Linux process: the parameter store survives a
// restart. The file is created (erased, 0xFF) or resized on open.
class FileNvm : public hal::Nvm {
 public:
  // Flash-like granules of the slow mode: a 4-byte program word (the STM32F4
  // programs 32 bits at a time) and a 256-byte erase step.
  static constexpr size_t kProgramWordBytes = 4;
  static constexpr size_t kEraseStepBytes = 256;

  FileNvm() = default;
  ~FileNvm() override;
  FileNvm(const FileNvm&) = delete;
  FileNvm& operator=(const FileNvm&) = delete;

  bool open(const char* path, size_t bytes);
  void close();
  bool is_open() const { return file_ != nullptr; }

  // Test-only (power-cut tests): > 0 writes every program word and erase step
  // to the file on its own (written through to the kernel) and sleeps this
  // long after each, so a SIGKILL of the process lands inside a save and can
  // tear it at any word. 0 (default): one write per call, no sleep.
  void set_write_delay_us(uint32_t us) { write_delay_us_ = us; }

  size_t size() const override { return size_; }
  bool read(size_t offset, void* dst, size_t len) override;
  bool erase(size_t offset, size_t len) override;
  bool write(size_t offset, const void* src, size_t len) override;

 private:
  bool put(size_t offset, const void* src, size_t len);  // fwrite + fflush
  void pause() const;                                    // the slow mode's sleep

  std::FILE* file_ = nullptr;
  size_t size_ = 0;
  uint32_t write_delay_us_ = 0;
};

// A clock that moves only when told (lockstep SIL).
class ManualClock : public hal::Clock {
 public:
  explicit ManualClock(uint64_t start_us = 0) : now_us_(start_us) {}
  void advance_us(uint64_t us) { now_us_ += us; }
  void set_us(uint64_t us) { now_us_ = us; }
  uint64_t now_us() override { return now_us_; }

 private:
  uint64_t now_us_;
};

// Fixed-capacity FIFO of frames (no allocation after construction).
class FrameRing {
 public:
  explicit FrameRing(size_t capacity) : buf_(capacity) {}
  bool push(const hal::CanFrame& f);
  bool pop(hal::CanFrame& f);
  void clear() { head_ = tail_ = count_ = 0; }
  size_t size() const { return count_; }
  size_t capacity() const { return buf_.size(); }

 private:
  std::vector<hal::CanFrame> buf_;
  size_t head_ = 0, tail_ = 0, count_ = 0;
};

// CAN as two bounded queues: the test (or the sim bus bridge) injects frames
// the core will receive and takes the frames the core sent.
class QueueCan : public hal::Can {
 public:
  static constexpr size_t kDefaultCapacity = 256;
  explicit QueueCan(size_t capacity = kDefaultCapacity)
      : rx_(capacity), tx_(capacity), events_(kEventCapacity) {}

  // hal::Can (the core's side).
  bool send(const hal::CanFrame& frame) override;  // false when TX full or bus-off
  bool receive(hal::CanFrame& frame) override;
  hal::CanEvent poll_event() override;
  void flush_tx() override;  // drops queued TX (counted in tx_flushed())

  // The test's side. inject() returns false (and queues a kRxOverflow event
  // once per overflow burst) when the RX queue is full.
  bool inject(const hal::CanFrame& frame);
  bool take_sent(hal::CanFrame& frame);
  void inject_event(hal::CanEvent event);
  // Bus-off refuses send() until cleared; the events are the caller's to inject.
  void set_bus_off(bool off) { bus_off_ = off; }

  size_t rx_pending() const { return rx_.size(); }
  size_t tx_pending() const { return tx_.size(); }
  uint32_t rx_dropped() const { return rx_dropped_; }
  uint32_t tx_dropped() const { return tx_dropped_; }
  uint32_t tx_flushed() const { return tx_flushed_; }

 private:
  static constexpr size_t kEventCapacity = 32;
  FrameRing rx_, tx_;
  std::vector<hal::CanEvent> events_;
  size_t ev_head_ = 0, ev_count_ = 0;
  bool bus_off_ = false;
  bool overflow_reported_ = false;
  uint32_t rx_dropped_ = 0, tx_dropped_ = 0, tx_flushed_ = 0;
};

}  // namespace turbot::sim
