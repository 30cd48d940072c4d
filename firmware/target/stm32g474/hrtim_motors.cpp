#include "stm32g474/hrtim_motors.h"

#include "stm32g474/board_pins.h"
#include "stm32g474/registers.h"

namespace turbot::target::g474 {
namespace {

using namespace hrtim;

constexpr uint32_t kMinCompare = 3;

constexpr uint32_t unit_base(int unit) {
  return kHrtim1 + kUnitStride * (1u + static_cast<uint32_t>(unit));
}

// OENR/ODISR bit of an output: TA1 = bit 0, TA2 = bit 1, TB1 = bit 2, ...
constexpr uint32_t output_bit(const PwmChannel& c) { return 1u << (2u * c.unit + (c.output - 1u)); }

uint32_t all_outputs() {
  uint32_t m = 0;
  for (const PwmChannel& c : kPwmChannels) m |= output_bit(c);
  return m;
}

void set_pin(uint32_t port, uint8_t pin, bool high) {
  reg(port, gpio::kBsrr) = high ? (1u << pin) : (1u << (pin + 16));
}

}  // namespace

void HrtimMotors::init() {
  reg(kRcc, rcc::kApb2enr) |= 1u << 26;  // HRTIM1EN
  reg(kRcc, rcc::kAhb2enr) |= 1u << 4;   // GPIOEEN
  enable(false);
  for (int unit = 0; unit < 5; ++unit) {
    const uint32_t b = unit_base(unit);
    reg(b, kTimCr) = kTimCrCont | kTimCrPreen | 0x5u;  // continuous, preload, CKPSC=101
    reg(b, kPer) = kPeriodCounts;
    reg(b, kCmp1) = kMinCompare;
    reg(b, kCmp2) = kMinCompare;
    reg(b, kSet1) = 0;  // zero duty until set_duty (see there)
    reg(b, kRst1) = kRstCmp1;
    reg(b, kSet2) = 0;
    reg(b, kRst2) = kRstCmp2;
    reg(b, kFlt) = 1u;  // FLT1 (hardware e-stop chain) acts on this unit
  }
  // Start timer units A..E together (master MCR TACEN..TECEN).
  reg(kHrtim1, kMcr) |= 0x1Fu * kMcrTaCen;
  // GPIOE: direction pins and the gate-driver enable as outputs (MODER=01).
  uint32_t moder = reg(kDirectionPort, gpio::kModer);
  for (const PwmChannel& c : kPwmChannels) {
    moder = (moder & ~(3u << (2 * c.dir_pin))) | (1u << (2 * c.dir_pin));
  }
  moder = (moder & ~(3u << (2 * kDriveEnablePin))) | (1u << (2 * kDriveEnablePin));
  reg(kDirectionPort, gpio::kModer) = moder;
  // (HRTIM output pins to their alternate function: board wiring.)
}

void HrtimMotors::set_duty(int joint, float duty) {
  if (joint < 0 || joint >= hal::kJointCount) return;
  if (!(duty >= -1.0f && duty <= 1.0f)) {  // also catches NaN
    ++rejected_;
    duty = 0.0f;
  }
  const PwmChannel& c = kPwmChannels[joint];
  const float magnitude = duty < 0.0f ? -duty : duty;
  const uint32_t cmp = static_cast<uint32_t>(magnitude * static_cast<float>(kPeriodCounts) + 0.5f);
  set_pin(kDirectionPort, c.dir_pin, duty < 0.0f);
  const uint32_t b = unit_base(c.unit);
  // A compare below 3 fHRTIM periods is not allowed (RM0440 27.3.4) and may
  // never match: the output would stay set, i.e. full duty. Zero duty
  // therefore removes the set event instead (output held at its reset level).
  reg(b, c.output == 1 ? kSet1 : kSet2) = cmp < kMinCompare ? 0u : kSetPer;
  reg(b, c.output == 1 ? kCmp1 : kCmp2) = cmp < kMinCompare ? kMinCompare : cmp;
}

void HrtimMotors::enable(bool on) {
  const uint32_t outputs = all_outputs();
  if (on) {
    set_pin(kDriveEnablePort, kDriveEnablePin, true);
    reg(kHrtim1, kCommon + kOenr) = outputs;
  } else {
    reg(kHrtim1, kCommon + kOdisr) = outputs;
    set_pin(kDriveEnablePort, kDriveEnablePin, false);
  }
  enabled_ = on;
}

}  // namespace turbot::target::g474
