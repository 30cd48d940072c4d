#include "sim/sim_hal.h"

#include <time.h>

#include <cstring>

namespace turbot::sim {

// --- PlantHal ------------------------------------------------------------------

void PlantHal::set_duty(int joint, float duty) {
  if (joint < 0 || joint >= kJointCount) return;
  duty_[joint] = duty;
  plant_.set_duty(joint, duty);
}

void PlantHal::enable(bool on) { plant_.enable(on); }

int32_t PlantHal::count(int joint) { return plant_.encoder_count(joint); }

uint16_t PlantHal::pot_raw(int joint) { return plant_.pot_raw(joint); }

float PlantHal::duty(int joint) const {
  return (joint < 0 || joint >= kJointCount) ? 0.0f : duty_[joint];
}

// --- RamNvm --------------------------------------------------------------------

bool RamNvm::take_byte() {
  if (budget_ == 0) return false;
  if (budget_ > 0) --budget_;
  ++touched_;
  return true;
}

void RamNvm::cut_after(long bytes_written) { budget_ = bytes_written < 0 ? -1 : bytes_written; }

void RamNvm::fill(uint8_t value) { std::memset(mem_.data(), value, mem_.size()); }

bool RamNvm::read(size_t offset, void* dst, size_t len) {
  if (offset > mem_.size() || len > mem_.size() - offset) return false;
  // Reading needs power too, but tests read after "reboot" (cut_after(-1)).
  std::memcpy(dst, mem_.data() + offset, len);
  return true;
}

bool RamNvm::erase(size_t offset, size_t len) {
  if (offset > mem_.size() || len > mem_.size() - offset) return false;
  for (size_t i = 0; i < len; ++i) {
    if (!take_byte()) return false;
    mem_[offset + i] = 0xFF;
  }
  return true;
}

bool RamNvm::write(size_t offset, const void* src, size_t len) {
  if (offset > mem_.size() || len > mem_.size() - offset) return false;
  const auto* p = static_cast<const uint8_t*>(src);
  for (size_t i = 0; i < len; ++i) {
    if (!take_byte()) return false;
    mem_[offset + i] &= p[i];  // NOR flash: programming only clears bits
  }
  return true;
}

// --- FileNvm -------------------------------------------------------------------

FileNvm::~FileNvm() { close(); }

void FileNvm::close() {
  if (file_ != nullptr) std::fclose(file_);
  file_ = nullptr;
  size_ = 0;
}

bool FileNvm::open(const char* path, size_t bytes) {
  close();
  if (path == nullptr || bytes == 0) return false;
  std::FILE* f = std::fopen(path, "r+b");
  if (f == nullptr) f = std::fopen(path, "w+b");
  if (f == nullptr) return false;
  // Extend (or create) with erased bytes; a longer file keeps its first bytes.
  if (std::fseek(f, 0, SEEK_END) != 0) {
    std::fclose(f);
    return false;
  }
  const long have = std::ftell(f);
  if (have < 0) {
    std::fclose(f);
    return false;
  }
  for (size_t i = static_cast<size_t>(have); i < bytes; ++i) {
    if (std::fputc(0xFF, f) == EOF) {
      std::fclose(f);
      return false;
    }
  }
  std::fflush(f);
  file_ = f;
  size_ = bytes;
  return true;
}

bool FileNvm::read(size_t offset, void* dst, size_t len) {
  if (file_ == nullptr || offset > size_ || len > size_ - offset) return false;
  if (std::fseek(file_, static_cast<long>(offset), SEEK_SET) != 0) return false;
  return std::fread(dst, 1, len, file_) == len;
}

bool FileNvm::put(size_t offset, const void* src, size_t len) {
  if (std::fseek(file_, static_cast<long>(offset), SEEK_SET) != 0) return false;
  if (std::fwrite(src, 1, len, file_) != len) return false;
  return std::fflush(file_) == 0;
}

void FileNvm::pause() const {
  // Relative sleep, EINTR ignored: a signal shortens one pause, which only
  // moves where a kill can land.
  timespec ts{};
  ts.tv_sec = static_cast<time_t>(write_delay_us_ / 1000000u);
  ts.tv_nsec = static_cast<long>(write_delay_us_ % 1000000u) * 1000L;
  nanosleep(&ts, nullptr);
}

bool FileNvm::erase(size_t offset, size_t len) {
  if (file_ == nullptr || offset > size_ || len > size_ - offset) return false;
  uint8_t ff[kEraseStepBytes];
  std::memset(ff, 0xFF, sizeof ff);
  // One write(2) per erase step: the fflush after each keeps the stdio buffer
  // from merging them, so a kill leaves a partly erased region, as a cut does.
  for (size_t done = 0; done < len;) {
    const size_t n = (len - done) < sizeof ff ? (len - done) : sizeof ff;
    if (!put(offset + done, ff, n)) return false;
    done += n;
    if (write_delay_us_ > 0) pause();
  }
  return true;
}

bool FileNvm::write(size_t offset, const void* src, size_t len) {
  if (file_ == nullptr || offset > size_ || len > size_ - offset) return false;
  if (write_delay_us_ == 0) return put(offset, src, len);
  const auto* p = static_cast<const uint8_t*>(src);
  for (size_t done = 0; done < len;) {
    const size_t n = (len - done) < kProgramWordBytes ? (len - done) : kProgramWordBytes;
    if (!put(offset + done, p + done, n)) return false;
    done += n;
    pause();
  }
  return true;
}

// --- FrameRing / QueueCan ------------------------------------------------------

bool FrameRing::push(const hal::CanFrame& f) {
  if (count_ == buf_.size()) return false;
  buf_[tail_] = f;
  tail_ = (tail_ + 1) % buf_.size();
  ++count_;
  return true;
}

bool FrameRing::pop(hal::CanFrame& f) {
  if (count_ == 0) return false;
  f = buf_[head_];
  head_ = (head_ + 1) % buf_.size();
  --count_;
  return true;
}

bool QueueCan::send(const hal::CanFrame& frame) {
  if (bus_off_ || !tx_.push(frame)) {
    ++tx_dropped_;
    return false;
  }
  return true;
}

bool QueueCan::receive(hal::CanFrame& frame) {
  const bool got = rx_.pop(frame);
  if (rx_.size() == 0) overflow_reported_ = false;
  return got;
}

hal::CanEvent QueueCan::poll_event() {
  if (ev_count_ == 0) return hal::CanEvent::kNone;
  const hal::CanEvent e = events_[ev_head_];
  ev_head_ = (ev_head_ + 1) % events_.size();
  --ev_count_;
  return e;
}

void QueueCan::flush_tx() {
  tx_flushed_ += static_cast<uint32_t>(tx_.size());
  tx_.clear();
}

bool QueueCan::inject(const hal::CanFrame& frame) {
  if (rx_.push(frame)) return true;
  ++rx_dropped_;
  if (!overflow_reported_) {
    inject_event(hal::CanEvent::kRxOverflow);
    overflow_reported_ = true;
  }
  return false;
}

bool QueueCan::take_sent(hal::CanFrame& frame) { return tx_.pop(frame); }

void QueueCan::inject_event(hal::CanEvent event) {
  if (event == hal::CanEvent::kNone || ev_count_ == events_.size()) return;
  events_[(ev_head_ + ev_count_) % events_.size()] = event;
  ++ev_count_;
}

}  // namespace turbot::sim
