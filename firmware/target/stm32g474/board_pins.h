// Peripheral assignment of the TURBot actuation board on an STM32G474:
// which timer decodes which encoder, which HRTIM output drives which bridge,
// which ADC channel reads which pot. The memory map (512 KiB flash, 128 KiB
// SRAM) is the same for the G474RE (LQFP64), VE (LQFP100) and QE (LQFP128);
// ten axes need 10 PWM + 10 DIR + 20 encoder + 10 pot + CAN + enable/e-stop
// pins (~56 I/O), more than the RE's 51, so the board uses the VE package.
// Pin numbers and alternate functions are board wiring: to be fixed with the
// schematic (DS12288 table 13), which is why they are not hard-coded here.
//
// Joints: 0..2 segment 1 (Maxon RE13, MR 256 CPT), 3..5 segment 2 and 6..8
// segment 3 (Micromo 1331T, 400 lines), 9 insertion stage (profile order).
#pragma once

#include <cstdint>

#include "stm32g474/registers.h"

namespace turbot::target::g474 {

// ---- Encoders: the G474 has seven timers with a quadrature encoder
// interface (TIM1/2/3/4/5/8/20, SMS=0011 x4 decoding) plus LPTIM1 (ENC=1):
// eight on chip. Joints 8 and 9 use an external 32-bit quadrature counter
// (LSI LS7366R) each, on SPI1 with one chip select per chip.
enum class EncoderKind : uint8_t { kTim32, kTim16, kLptim16, kSpiCounter };
struct EncoderChannel {
  EncoderKind kind;
  uint32_t base;   // timer or SPI base address
  uint8_t spi_cs;  // kSpiCounter: chip-select index (GPIOD pin)
};
inline constexpr EncoderChannel kEncoderChannels[10] = {
    {EncoderKind::kTim32, kTim2, 0},      {EncoderKind::kTim32, kTim5, 0},
    {EncoderKind::kTim16, kTim3, 0},      {EncoderKind::kTim16, kTim4, 0},
    {EncoderKind::kTim16, kTim1, 0},      {EncoderKind::kTim16, kTim8, 0},
    {EncoderKind::kTim16, kTim20, 0},     {EncoderKind::kLptim16, kLptim1, 0},
    {EncoderKind::kSpiCounter, kSpi1, 0}, {EncoderKind::kSpiCounter, kSpi1, 1},
};

// ---- Motor PWM: HRTIM1 timer units A..E, two outputs each (TxA1/TxA2 ...),
// one H-bridge per output in PWM + direction mode (e.g. DRV8876 PH/EN): the
// output is the EN (duty) pin, a GPIOE pin the PH (direction) pin. Both
// outputs of a unit share its period; each has its own compare (CMP1 for
// output 1, CMP2 for output 2).
struct PwmChannel {
  uint8_t unit;     // 0 = timer A ... 4 = timer E
  uint8_t output;   // 1 or 2
  uint8_t dir_pin;  // GPIOE pin of the bridge's direction input
};
inline constexpr PwmChannel kPwmChannels[10] = {
    {0, 1, 0}, {0, 2, 1}, {1, 1, 2}, {1, 2, 3}, {2, 1, 4},
    {2, 2, 5}, {3, 1, 6}, {3, 2, 7}, {4, 1, 8}, {4, 2, 9},
};
// Gate-driver enable (all bridges, active high, pulled down on the board so
// reset, boot and a watchdog reset all leave the drives off).
inline constexpr uint32_t kDriveEnablePort = kGpioE;
inline constexpr uint8_t kDriveEnablePin = 15;
inline constexpr uint32_t kDirectionPort = kGpioE;

// ---- Pots: ADC1 and ADC2, five channels each, regular sequence in
// continuous mode, DMA circular into a buffer the tick reads.
struct PotChannel {
  uint8_t adc;      // 1 or 2
  uint8_t channel;  // ADCx_INn
};
inline constexpr PotChannel kPotChannels[10] = {
    {1, 1}, {1, 2}, {1, 3}, {1, 4}, {1, 5}, {2, 1}, {2, 2}, {2, 3}, {2, 4}, {2, 5},
};

// ---- Node id: six DIP switches on GPIOD[8..13], read once at boot (active
// low); 0 (all off) is not a valid node and falls back to node 1.
inline constexpr uint32_t kNodeIdPort = kGpioD;
inline constexpr uint8_t kNodeIdFirstPin = 8;

}  // namespace turbot::target::g474
