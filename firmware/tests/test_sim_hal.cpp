// SIL HAL backends: frame queues (bounds, overflow event, flush, bus-off),
// the manual clock, and the plant behind the motor/encoder/ADC interfaces.
#include <cstring>

#include "check.h"
#include "core/units.h"
#include "sim/sim_hal.h"

using turbot::hal::CanEvent;
using turbot::hal::CanFrame;
using turbot::sim::QueueCan;

namespace {

CanFrame frame(uint32_t id, uint8_t b0) {
  CanFrame f;
  f.id = id;
  f.dlc = 2;
  f.data[0] = b0;
  f.data[1] = static_cast<uint8_t>(~b0);
  return f;
}

void test_queue_can() {
  QueueCan can(4);
  turbot::hal::Can& core_side = can;
  CanFrame f;
  CHECK(!core_side.receive(f));
  CHECK(core_side.poll_event() == CanEvent::kNone);
  // FIFO order, both directions.
  for (uint8_t i = 0; i < 4; ++i) CHECK(can.inject(frame(0x100 + i, i)));
  CHECK_EQ(can.rx_pending(), 4u);
  // Full: refused, counted, one overflow event per burst.
  CHECK(!can.inject(frame(0x1FF, 9)));
  CHECK(!can.inject(frame(0x1FF, 9)));
  CHECK_EQ(can.rx_dropped(), 2u);
  CHECK(core_side.poll_event() == CanEvent::kRxOverflow);
  CHECK(core_side.poll_event() == CanEvent::kNone);
  for (uint8_t i = 0; i < 4; ++i) {
    CHECK(core_side.receive(f));
    CHECK_EQ(f.id, 0x100u + i);
    CHECK_EQ(f.data[0], i);
    CHECK_EQ(f.data[1], static_cast<uint8_t>(~i));
  }
  CHECK(!core_side.receive(f));
  CHECK(can.inject(frame(0x1FF, 9)));  // space again
  for (uint8_t i = 0; i < 4; ++i) CHECK(core_side.send(frame(0x200 + i, i)));
  CHECK(!core_side.send(frame(0x2FF, 0)));
  CHECK_EQ(can.tx_dropped(), 1u);
  CHECK(can.take_sent(f));
  CHECK_EQ(f.id, 0x200u);
  // flush_tx drops what is queued (the e-stop rule): nothing stale goes out.
  core_side.flush_tx();
  CHECK_EQ(can.tx_flushed(), 3u);
  CHECK(!can.take_sent(f));
  // Bus-off refuses sends until cleared; events are delivered in order.
  can.set_bus_off(true);
  can.inject_event(CanEvent::kBusOff);
  CHECK(!core_side.send(frame(0x201, 1)));
  can.set_bus_off(false);
  can.inject_event(CanEvent::kBusRecovered);
  CHECK(core_side.poll_event() == CanEvent::kBusOff);
  CHECK(core_side.poll_event() == CanEvent::kBusRecovered);
  CHECK(core_side.send(frame(0x201, 1)));
  CHECK_EQ(can.tx_pending(), 1u);
  // Ring wrap-around over many frames keeps order.
  QueueCan big;
  uint32_t next_in = 0, next_out = 0;
  bool ordered = true;
  for (int round = 0; round < 100; ++round) {
    for (int k = 0; k < 200; ++k) big.inject(frame(next_in++ & 0x7FF, 0));
    while (big.receive(f)) ordered = ordered && f.id == (next_out++ & 0x7FF);
  }
  CHECK(ordered);
  CHECK_EQ(next_out, 20000u);
}

void test_clock() {
  turbot::sim::ManualClock clock(5);
  turbot::hal::Clock& c = clock;
  CHECK_EQ(c.now_us(), 5u);
  clock.advance_us(1000);
  CHECK_EQ(c.now_us(), 1005u);
  clock.set_us(1ull << 40);
  CHECK_EQ(c.now_us(), 1ull << 40);
}

void test_plant_hal() {
  turbot::sim::PlantOptions o;
  o.initial_backbone_mm[6] = -1.5f;
  turbot::sim::Plant plant(o);
  turbot::sim::PlantHal hal(plant);
  turbot::hal::Hal h;
  h.motors = &hal;
  h.encoders = &hal;
  h.adc = &hal;
  // Pot through the HAL reads the joint's position (within linearity + noise).
  double sum = 0;
  for (int i = 0; i < 1000; ++i) sum += turbot::core::pot_raw_to_mm(6, h.adc->pot_raw(6));
  CHECK_NEAR(sum / 1000.0, -1.5, 0.015);
  // Duty is ignored until the drivers are enabled (the insertion stage: no
  // backbone load that could back-drive it while the bridge is open).
  h.motors->set_duty(9, 0.5f);
  CHECK_NEAR(hal.duty(9), 0.5f, 0.0);
  for (int i = 0; i < 100; ++i) plant.step(1e-3f);
  CHECK_EQ(h.encoders->count(9), 0);
  h.motors->enable(true);
  CHECK(hal.enabled());
  for (int i = 0; i < 100; ++i) plant.step(1e-3f);
  const int32_t c = h.encoders->count(9);
  CHECK(c > 0);
  CHECK_NEAR(turbot::core::encoder_counts_to_mm(9, c), plant.motor_side_mm(9),
             turbot::core::encoder_mm_per_count(9) * 1.01f);
  h.motors->enable(false);
  CHECK(!plant.enabled());
  // Out-of-range joints are harmless.
  h.motors->set_duty(10, 1.0f);
  h.motors->set_duty(-1, 1.0f);
  CHECK_EQ(h.encoders->count(10), 0);
  CHECK_EQ(h.adc->pot_raw(-3), 0);
  CHECK_NEAR(hal.duty(10), 0.0f, 0.0);
}

}  // namespace

int main() {
  test_queue_can();
  test_clock();
  test_plant_hal();
  return check::finish("test_sim_hal");
}
