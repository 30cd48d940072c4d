#include "stm32g474/pot_adc.h"

#include "stm32g474/board_pins.h"
#include "stm32g474/registers.h"

namespace turbot::target::g474 {
namespace {

using namespace adc;

constexpr uint32_t kSmp247Cycles = 0x6u;  // SMPx = 110: 247.5 ADC cycles

void start_adc(uint32_t base, const uint8_t (&channels)[5]) {
  // Out of deep power-down, regulator on, wait t_ADCVREG_STUP (20 us).
  reg(base, kCr) = 0;
  reg(base, kCr) = kCrAdvregen;
  for (volatile int i = 0; i < 4000; ++i) {
  }
  // Single-ended calibration, then enable and wait for ADRDY.
  reg(base, kCr) |= kCrAdcal;
  while ((reg(base, kCr) & kCrAdcal) != 0) {
  }
  reg(base, kIsr) = kIsrAdrdy;
  reg(base, kCr) |= kCrAden;
  while ((reg(base, kIsr) & kIsrAdrdy) == 0) {
  }
  // 12-bit, continuous, DMA circular, overrun overwrites (the newest wins).
  reg(base, kCfgr) = kCfgrCont | kCfgrDmaen | kCfgrDmacfg | kCfgrOvrmod;
  reg(base, kCfgr2) = kCfgr2Rovse | kOvsr16x | kOvss4Bits;
  // Sequence of 5 (L = 4): SQ1..SQ4 in SQR1, SQ5 in SQR2.
  reg(base, kSqr1) =
      4u | (static_cast<uint32_t>(channels[0]) << 6) | (static_cast<uint32_t>(channels[1]) << 12) |
      (static_cast<uint32_t>(channels[2]) << 18) | (static_cast<uint32_t>(channels[3]) << 24);
  reg(base, kSqr2) = channels[4];
  uint32_t smpr1 = 0, smpr2 = 0;
  for (uint8_t ch : channels) {
    if (ch < 10) {
      smpr1 |= kSmp247Cycles << (3 * ch);
    } else {
      smpr2 |= kSmp247Cycles << (3 * (ch - 10));
    }
  }
  reg(base, kSmpr1) = smpr1;
  reg(base, kSmpr2) = smpr2;
}

void start_dma(int channel, uint32_t request, uint32_t adc_base, volatile uint16_t* dst) {
  const uint32_t ch = dma::channel(channel);
  reg(kDma1, ch + dma::kCcr) = 0;
  reg(kDmamux1, 4u * static_cast<uint32_t>(channel - 1)) = request;
  reg(kDma1, ch + dma::kCpar) = adc_base + kDr;
  reg(kDma1, ch + dma::kCmar) = reinterpret_cast<uint32_t>(dst);
  reg(kDma1, ch + dma::kCndtr) = 5;
  reg(kDma1, ch + dma::kCcr) =
      dma::kCcrCirc | dma::kCcrMinc | dma::kCcrPsize16 | dma::kCcrMsize16 | dma::kCcrEn;
}

}  // namespace

void PotAdc::init() {
  reg(kRcc, rcc::kAhb1enr) |= (1u << 0) | (1u << 2);  // DMA1, DMAMUX1
  reg(kRcc, rcc::kAhb2enr) |= 1u << 13;               // ADC12
  // ADC12 kernel clock from HCLK / 4 (CCR.CKMODE = 11): synchronous, no PLL.
  reg(kAdc12Common, kCommonCcr) = 0x3u << 16;
  uint8_t ch1[5] = {}, ch2[5] = {};
  int n1 = 0, n2 = 0;
  for (const PotChannel& p : kPotChannels) {
    if (p.adc == 1) {
      ch1[n1++] = p.channel;
    } else {
      ch2[n2++] = p.channel;
    }
  }
  start_adc(kAdc1, ch1);
  start_adc(kAdc2, ch2);
  start_dma(1, dma::kMuxReqAdc1, kAdc1, samples_[0]);
  start_dma(2, dma::kMuxReqAdc2, kAdc2, samples_[1]);
  reg(kAdc1, kCr) |= kCrAdstart;
  reg(kAdc2, kCr) |= kCrAdstart;
}

uint16_t PotAdc::pot_raw(int joint) {
  if (joint < 0 || joint >= hal::kJointCount) return 0;
  // Rank of the joint within its ADC's sequence (order of kPotChannels).
  const int adc_index = kPotChannels[joint].adc - 1;
  int rank = 0;
  for (int j = 0; j < joint; ++j) rank += kPotChannels[j].adc == kPotChannels[joint].adc;
  return samples_[adc_index][rank];
}

}  // namespace turbot::target::g474
