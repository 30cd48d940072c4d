#include "stm32g474/quadrature_encoders.h"

#include "stm32g474/board_pins.h"
#include "stm32g474/registers.h"

namespace turbot::target::g474 {
namespace {

// LS7366R opcodes (LSI datasheet): IR = [op:2][reg:3][x:3].
constexpr uint8_t kLsWriteMdr0 = 0x88, kLsClearCntr = 0x20, kLsReadCntr = 0x60;
constexpr uint8_t kLsMdr0X4FreeRun = 0x03;  // x4 quadrature, free-running count

// SPI1 registers (RM0440 39.7): CR1 0x00, SR 0x08, DR 0x0C.
constexpr uint32_t kSpiCr1 = 0x00, kSpiSr = 0x08, kSpiDr = 0x0C;
constexpr uint32_t kSpiSrRxne = 1u << 0, kSpiSrTxe = 1u << 1, kSpiSrBsy = 1u << 7;
// Chip selects of the two counters: GPIOD pins 0 and 1 (active low).
constexpr uint32_t kCsPort = kGpioD;

void cs(uint8_t index, bool active) {
  reg(kCsPort, gpio::kBsrr) = active ? (1u << (index + 16)) : (1u << index);
}

uint8_t spi_xfer(uint8_t out) {
  while ((reg(kSpi1, kSpiSr) & kSpiSrTxe) == 0) {
  }
  *reinterpret_cast<volatile uint8_t*>(kSpi1 + kSpiDr) = out;  // 8-bit access
  while ((reg(kSpi1, kSpiSr) & kSpiSrRxne) == 0) {
  }
  return *reinterpret_cast<volatile uint8_t*>(kSpi1 + kSpiDr);
}

// One LS7366R transaction: opcode + n data bytes; ~4 us at 10.6 MHz SCK.
uint32_t ls7366_transfer(uint8_t index, uint8_t opcode, int bytes, uint32_t value) {
  cs(index, true);
  spi_xfer(opcode);
  uint32_t in = 0;
  for (int i = bytes - 1; i >= 0; --i) {
    in = (in << 8) | spi_xfer(static_cast<uint8_t>(value >> (8 * i)));
  }
  while ((reg(kSpi1, kSpiSr) & kSpiSrBsy) != 0) {
  }
  cs(index, false);
  return in;
}

}  // namespace

void QuadratureEncoders::init() {
  // Clocks: TIM2/3/4/5 + LPTIM1 (APB1ENR1 bits 0..3, 31), TIM1/8/20 + SPI1
  // (APB2ENR bits 11, 13, 20, 12), GPIOD for the chip selects.
  reg(kRcc, rcc::kApb1enr1) |= 0xFu | (1u << 31);
  reg(kRcc, rcc::kApb2enr) |= (1u << 11) | (1u << 13) | (1u << 20) | (1u << 12);
  reg(kRcc, rcc::kAhb2enr) |= 1u << 3;
  for (int j = 0; j < hal::kJointCount; ++j) {
    const EncoderChannel& ch = kEncoderChannels[j];
    switch (ch.kind) {
      case EncoderKind::kTim32:
      case EncoderKind::kTim16:
        reg(ch.base, tim::kCr1) = 0;
        reg(ch.base, tim::kCcmr1) = tim::kCcmr1Ti1Ti2 | tim::kCcmr1Filter;
        reg(ch.base, tim::kCcer) = 0;  // both inputs non-inverted
        reg(ch.base, tim::kSmcr) = tim::kSmcrEncoderX4;
        reg(ch.base, tim::kArr) = ch.kind == EncoderKind::kTim32 ? 0xFFFFFFFFu : 0xFFFFu;
        reg(ch.base, tim::kCnt) = 0;
        reg(ch.base, tim::kCr1) = tim::kCr1Cen;
        break;
      case EncoderKind::kLptim16:
        reg(ch.base, lptim::kCfgr) = lptim::kCfgrEnc;  // encoder mode, internal clock
        reg(ch.base, lptim::kCr) = lptim::kCrEnable;
        reg(ch.base, lptim::kArr) = 0xFFFFu;
        reg(ch.base, lptim::kCr) = lptim::kCrEnable | lptim::kCrCntstrt;
        break;
      case EncoderKind::kSpiCounter:
        // SPI1 master, mode 0, SCK = 170 MHz / 16 = 10.6 MHz (LS7366R: max
        // 40 MHz at 5 V, derate at 3.3 V), software NSS.
        reg(kSpi1, kSpiCr1) = (1u << 2) | (0x3u << 3) | (1u << 8) | (1u << 9) | (1u << 6);
        reg(kCsPort, gpio::kModer) = (reg(kCsPort, gpio::kModer) & ~(0xFu)) | 0x5u;
        cs(ch.spi_cs, false);
        ls7366_transfer(ch.spi_cs, kLsWriteMdr0, 1, kLsMdr0X4FreeRun);
        ls7366_transfer(ch.spi_cs, kLsClearCntr, 0, 0);
        break;
    }
    last_raw_[j] = read_raw(j);
    accumulated_[j] = 0;
  }
}

uint32_t QuadratureEncoders::read_raw(int joint) {
  const EncoderChannel& ch = kEncoderChannels[joint];
  switch (ch.kind) {
    case EncoderKind::kTim32:
    case EncoderKind::kTim16:
      return reg(ch.base, tim::kCnt);
    case EncoderKind::kLptim16: {
      // LPTIM runs asynchronously to the bus: read until two reads agree
      // (RM0440 32.4.14).
      uint32_t a, b;
      do {
        a = reg(ch.base, lptim::kCnt);
        b = reg(ch.base, lptim::kCnt);
      } while (a != b);
      return a;
    }
    case EncoderKind::kSpiCounter:
      return ls7366_transfer(ch.spi_cs, kLsReadCntr, 4, 0);
  }
  return 0;
}

int32_t QuadratureEncoders::count(int joint) {
  if (joint < 0 || joint >= hal::kJointCount) return 0;
  const uint32_t raw = read_raw(joint);
  const EncoderKind kind = kEncoderChannels[joint].kind;
  const bool wide = kind == EncoderKind::kTim32 || kind == EncoderKind::kSpiCounter;
  // Signed difference modulo the counter width: wraps are invisible.
  const int32_t delta = wide ? static_cast<int32_t>(raw - last_raw_[joint])
                             : static_cast<int16_t>(static_cast<uint16_t>(raw - last_raw_[joint]));
  last_raw_[joint] = raw;
  accumulated_[joint] += delta;
  return accumulated_[joint];
}

}  // namespace turbot::target::g474
