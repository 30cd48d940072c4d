// hal::Nvm on the internal flash: the two-slot parameter store
// (core/param_store.h, 2 x 4 KiB) in the last four 2 KiB pages of bank 2,
// 0x0807E000..0x0807FFFF (reserved as region PARAMS in stm32g474re.ld).
//
// Why bank 2: the code runs from bank 1, so erasing or programming bank 2
// does not stall instruction fetches (read-while-write between banks, DBANK
// = 1). Erase is still ~22 ms per page (datasheet t_ERASE), which is why the
// core must only SAVE outside ENABLED and the IWDG allows 100 ms.
//
// Flash is programmed in 64-bit double words with ECC; a double word can be
// programmed once per erase. The store writes byte ranges (values, then the
// header, CRC and magic), so this backend assembles double words in a small
// table of open entries and programs one only when all its 8 bytes have been
// written. The store's order completes double word 0 (magic + version)
// last, so the slot's commit point stays a single program operation: a cut
// before it leaves the magic erased and the slot invalid, as the store
// expects. Reads return flash contents (open, unprogrammed bytes read 0xFF).
#pragma once

#include <cstddef>
#include <cstdint>

#include "hal/hal.h"
#include "stm32g474/dword_assembler.h"

namespace turbot::target::g474 {

class FlashNvm final : public hal::Nvm, private DoubleWordAssembler::Backend {
 public:
  static constexpr uint32_t kBase = 0x0807E000u;
  static constexpr size_t kBytes = 8192;

  size_t size() const override { return kBytes; }
  bool read(size_t offset, void* dst, size_t len) override;
  // offset and len multiples of the 2 KiB page.
  bool erase(size_t offset, size_t len) override;
  // Any byte range (see DoubleWordAssembler for when it refuses).
  bool write(size_t offset, const void* src, size_t len) override;

 private:
  bool program(uint32_t index, const uint8_t (&bytes)[8]) override;
  bool erased(uint32_t index) override;
  DoubleWordAssembler assembler_;
};

}  // namespace turbot::target::g474
