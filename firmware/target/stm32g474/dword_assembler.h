// Byte-range writes onto flash that programs 64-bit double words once per
// erase (STM32G4: ECC per double word, RM0440 3.3.7). Bytes are collected
// per double word in a few open entries; a double word is programmed when
// all 8 of its bytes have been written. Register-free, so the QEMU tests can
// run the parameter store through it (firmware/target/tests).
#pragma once

#include <cstddef>
#include <cstdint>

namespace turbot::target::g474 {

class DoubleWordAssembler {
 public:
  static constexpr int kOpenEntries = 4;

  // Where complete double words go. Protected non-virtual destructor: no
  // deleting destructor, so no operator delete reference (target heap ban).
  class Backend {
   public:
    virtual bool program(uint32_t index, const uint8_t (&bytes)[8]) = 0;
    virtual bool erased(uint32_t index) = 0;  // all 8 bytes 0xFF since the erase

   protected:
    ~Backend() = default;
  };

  // False if a byte lands in a double word already programmed, a byte is
  // written twice, more than kOpenEntries double words are open at once, or
  // the backend fails; bytes before the failing one stay written.
  bool write(Backend& backend, size_t offset, const uint8_t* src, size_t len);

  // Drop open entries inside [offset, offset + len) (after an erase).
  void forget(size_t offset, size_t len);

  int open_count() const;

 private:
  struct Open {
    bool used = false;
    uint32_t index = 0;  // double word index
    uint8_t mask = 0;    // bytes written so far
    uint8_t bytes[8] = {};
  };
  Open open_[kOpenEntries];
};

}  // namespace turbot::target::g474
