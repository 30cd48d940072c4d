// STM32G474 register map: only what the TURBot board code touches, with the
// reference manual's names (RM0440) so every access can be checked against
// it. Base addresses, register offsets, the FDCAN IR/PSR/NBTP and HRTIM MCR
// bits are checked against ST's stm32g474xx.h (cmsis-device-g4); the other
// bit positions follow RM0440 and are to be re-verified at board bring-up
// (this image links but has not run on a part yet).
#pragma once

#include <cstdint>

namespace turbot::target::g474 {

inline volatile uint32_t& reg(uint32_t base, uint32_t offset) {
  return *reinterpret_cast<volatile uint32_t*>(base + offset);
}

// ---- Memory map
inline constexpr uint32_t kFlashBase = 0x08000000u;    // 512 KiB, two 256 KiB banks
inline constexpr uint32_t kFlashBank2 = 0x08040000u;   // DBANK=1 (the default)
inline constexpr uint32_t kFlashPageBytes = 2048u;     // page size with DBANK=1
inline constexpr uint32_t kSramCanBase = 0x4000A400u;  // FDCAN message RAM

// ---- APB1
inline constexpr uint32_t kTim2 = 0x40000000u;
inline constexpr uint32_t kTim3 = 0x40000400u;
inline constexpr uint32_t kTim4 = 0x40000800u;
inline constexpr uint32_t kTim5 = 0x40000C00u;
inline constexpr uint32_t kTim6 = 0x40001000u;
inline constexpr uint32_t kIwdg = 0x40003000u;
inline constexpr uint32_t kFdcan1 = 0x40006400u;
inline constexpr uint32_t kFdcanConfig = 0x40006500u;  // CKDIV
inline constexpr uint32_t kPwr = 0x40007000u;
inline constexpr uint32_t kLptim1 = 0x40007C00u;
// ---- APB2
inline constexpr uint32_t kTim1 = 0x40012C00u;
inline constexpr uint32_t kSpi1 = 0x40013000u;
inline constexpr uint32_t kTim8 = 0x40013400u;
inline constexpr uint32_t kTim20 = 0x40015000u;
inline constexpr uint32_t kHrtim1 = 0x40016800u;
// ---- AHB1
inline constexpr uint32_t kDma1 = 0x40020000u;
inline constexpr uint32_t kDmamux1 = 0x40020800u;
inline constexpr uint32_t kRcc = 0x40021000u;
inline constexpr uint32_t kFlashR = 0x40022000u;
// ---- AHB2
inline constexpr uint32_t kGpioA = 0x48000000u;
inline constexpr uint32_t kGpioB = 0x48000400u;
inline constexpr uint32_t kGpioC = 0x48000800u;
inline constexpr uint32_t kGpioD = 0x48000C00u;
inline constexpr uint32_t kGpioE = 0x48001000u;
inline constexpr uint32_t kAdc1 = 0x50000000u;
inline constexpr uint32_t kAdc2 = 0x50000100u;
inline constexpr uint32_t kAdc12Common = 0x50000300u;
// ---- Cortex-M4 system
inline constexpr uint32_t kScbAircr = 0xE000ED0Cu;
inline constexpr uint32_t kDemcr = 0xE000EDFCu;
inline constexpr uint32_t kDwtCtrl = 0xE0001000u;
inline constexpr uint32_t kDwtCyccnt = 0xE0001004u;
inline constexpr uint32_t kNvicIser = 0xE000E100u;  // + 4 * (irq / 32)
inline constexpr uint32_t kNvicIpr = 0xE000E400u;   // one byte per irq

// ---- RCC (RM0440 7.4)
namespace rcc {
inline constexpr uint32_t kCr = 0x00, kCfgr = 0x08, kPllcfgr = 0x0C;
inline constexpr uint32_t kAhb1enr = 0x48, kAhb2enr = 0x4C, kApb1enr1 = 0x58, kApb2enr = 0x60;
inline constexpr uint32_t kCcipr = 0x88;
inline constexpr uint32_t kCrHsion = 1u << 8, kCrHsirdy = 1u << 10;
inline constexpr uint32_t kCrPllon = 1u << 24, kCrPllrdy = 1u << 25;
}  // namespace rcc

// ---- FLASH (RM0440 3.7)
namespace flash {
inline constexpr uint32_t kAcr = 0x00, kKeyr = 0x08, kSr = 0x10, kCr = 0x14;
inline constexpr uint32_t kKey1 = 0x45670123u, kKey2 = 0xCDEF89ABu;
inline constexpr uint32_t kAcrPrften = 1u << 8, kAcrIcen = 1u << 9, kAcrDcen = 1u << 10;
inline constexpr uint32_t kCrPg = 1u << 0, kCrPer = 1u << 1, kCrPnbShift = 3, kCrBker = 1u << 11;
inline constexpr uint32_t kCrStrt = 1u << 16, kCrLock = 1u << 31;
inline constexpr uint32_t kSrEop = 1u << 0, kSrBsy = 1u << 16;
// OPERR PROGERR WRPERR PGAERR SIZERR PGSERR MISSERR FASTERR (write 1 to clear).
inline constexpr uint32_t kSrErrors = 0x3FAu;
}  // namespace flash

// ---- General-purpose / advanced timers (RM0440 28-30)
namespace tim {
inline constexpr uint32_t kCr1 = 0x00, kSmcr = 0x08, kDier = 0x0C, kSr = 0x10, kEgr = 0x14;
inline constexpr uint32_t kCcmr1 = 0x18, kCcer = 0x20, kCnt = 0x24, kPsc = 0x28, kArr = 0x2C;
inline constexpr uint32_t kCr1Cen = 1u << 0;
inline constexpr uint32_t kSmcrEncoderX4 = 0x3u;  // SMS=0011: count on TI1 and TI2 edges
inline constexpr uint32_t kCcmr1Ti1Ti2 = (1u << 0) | (1u << 8);       // CC1S=01, CC2S=01
inline constexpr uint32_t kCcmr1Filter = (0x3u << 4) | (0x3u << 12);  // IC1F/IC2F: 8 samples
inline constexpr uint32_t kDierUie = 1u << 0, kSrUif = 1u << 0;
}  // namespace tim

// ---- LPTIM1 (RM0440 32): the eighth on-chip quadrature decoder
namespace lptim {
inline constexpr uint32_t kIcr = 0x04, kCfgr = 0x0C, kCr = 0x10, kArr = 0x18, kCnt = 0x1C;
inline constexpr uint32_t kCfgrEnc = 1u << 24, kCrEnable = 1u << 0, kCrCntstrt = 1u << 2;
}  // namespace lptim

// ---- HRTIM1 (RM0440 27): timer units A..F at 0x80 * (1 + unit)
namespace hrtim {
inline constexpr uint32_t kUnitStride = 0x80;
inline constexpr uint32_t kMcr = 0x000;  // master: TxCEN enables
inline constexpr uint32_t kTimCr = 0x00, kPer = 0x14, kCmp1 = 0x1C, kCmp2 = 0x24;
inline constexpr uint32_t kSet1 = 0x3C, kRst1 = 0x40, kSet2 = 0x44, kRst2 = 0x48;
inline constexpr uint32_t kFlt = 0x68;
inline constexpr uint32_t kCommon = 0x380;  // + kOenr / kOdisr / kOdsr
inline constexpr uint32_t kOenr = 0x14, kOdisr = 0x18, kOdsr = 0x1C;
inline constexpr uint32_t kTimCrCont = 1u << 3, kTimCrPreen = 1u << 27;
inline constexpr uint32_t kSetPer = 1u << 2, kRstCmp1 = 1u << 3, kRstCmp2 = 1u << 4;
inline constexpr uint32_t kMcrTaCen = 1u << 17;  // TBCEN..TFCEN follow
}  // namespace hrtim

// ---- ADC (RM0440 21)
namespace adc {
inline constexpr uint32_t kIsr = 0x00, kCr = 0x08, kCfgr = 0x0C, kCfgr2 = 0x10;
inline constexpr uint32_t kSmpr1 = 0x14, kSmpr2 = 0x18, kSqr1 = 0x30, kSqr2 = 0x34, kDr = 0x40;
inline constexpr uint32_t kCommonCcr = 0x08;
inline constexpr uint32_t kCrAden = 1u << 0, kCrAdstart = 1u << 2, kCrAdvregen = 1u << 28;
inline constexpr uint32_t kCrAdcal = 1u << 31, kIsrAdrdy = 1u << 0;
inline constexpr uint32_t kCfgrDmaen = 1u << 0, kCfgrDmacfg = 1u << 1, kCfgrCont = 1u << 13;
inline constexpr uint32_t kCfgrOvrmod = 1u << 12;
inline constexpr uint32_t kCfgr2Rovse = 1u << 0;
inline constexpr uint32_t kOvsr16x = 0x3u << 2;    // OVSR=011: 16 conversions summed
inline constexpr uint32_t kOvss4Bits = 0x4u << 5;  // OVSS=0100: sum >> 4 = 12-bit mean
}  // namespace adc

// ---- DMA1 / DMAMUX1 (RM0440 12-13)
namespace dma {
inline constexpr uint32_t channel(int n) { return 0x08u + 0x14u * static_cast<uint32_t>(n - 1); }
inline constexpr uint32_t kCcr = 0x00, kCndtr = 0x04, kCpar = 0x08, kCmar = 0x0C;
inline constexpr uint32_t kCcrEn = 1u << 0, kCcrCirc = 1u << 5, kCcrMinc = 1u << 7;
inline constexpr uint32_t kCcrPsize16 = 1u << 8, kCcrMsize16 = 1u << 10;
inline constexpr uint32_t kMuxReqAdc1 = 5, kMuxReqAdc2 = 36;  // DMAMUX request ids
}  // namespace dma

// ---- FDCAN1 (RM0440 44)
namespace fdcan {
inline constexpr uint32_t kCccr = 0x018, kNbtp = 0x01C, kEcr = 0x040, kPsr = 0x044;
inline constexpr uint32_t kIr = 0x050, kIe = 0x054, kIls = 0x058, kIle = 0x05C;
inline constexpr uint32_t kRxgfc = 0x080, kRxf0s = 0x090, kRxf0a = 0x094;
inline constexpr uint32_t kRxf1s = 0x098, kRxf1a = 0x09C;
inline constexpr uint32_t kTxbc = 0x0C0, kTxfqs = 0x0C4, kTxbrp = 0x0C8, kTxbar = 0x0CC;
inline constexpr uint32_t kTxbcr = 0x0D0;
inline constexpr uint32_t kCccrInit = 1u << 0, kCccrCce = 1u << 1, kCccrDar = 1u << 6;
inline constexpr uint32_t kPsrEp = 1u << 5, kPsrBo = 1u << 7;
inline constexpr uint32_t kIrRf0n = 1u << 0, kIrRf0l = 1u << 2, kIrRf1n = 1u << 3;
// The G4's FDCAN packs IR more tightly than the M_CAN of the H7 (EP at bit 17,
// not 23): checked against ST's stm32g474xx.h.
inline constexpr uint32_t kIrRf1l = 1u << 5, kIrTc = 1u << 7, kIrEp = 1u << 17;
inline constexpr uint32_t kIrBo = 1u << 19, kIrPea = 1u << 21;
inline constexpr uint32_t kTxfqsTfqf = 1u << 21, kTxbcTfqm = 1u << 24;
// Message RAM of FDCAN1 (fixed layout on the G4, 212 words): 28 standard
// filters, 8 extended filters, RX FIFO 0 and 1 (3 elements each), TX event
// FIFO (3), TX buffers (3). An element is 18 words (FD-sized) even for
// classic frames: header, header, 16 data words.
inline constexpr uint32_t kRamStdFilters = 0x000, kRamRxFifo0 = 0x0B0, kRamRxFifo1 = 0x188;
inline constexpr uint32_t kRamTxBuffers = 0x278, kRamElementBytes = 18 * 4;
}  // namespace fdcan

// ---- GPIO (RM0440 9)
namespace gpio {
inline constexpr uint32_t kModer = 0x00, kIdr = 0x10, kBsrr = 0x18, kAfrl = 0x20, kAfrh = 0x24;
}  // namespace gpio

// ---- IWDG (RM0440 41)
namespace iwdg {
inline constexpr uint32_t kKr = 0x00, kPr = 0x04, kRlr = 0x08;
inline constexpr uint32_t kKeyStart = 0xCCCC, kKeyReload = 0xAAAA, kKeyUnlock = 0x5555;
}  // namespace iwdg

}  // namespace turbot::target::g474
