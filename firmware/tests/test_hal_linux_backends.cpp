// The Linux CAN backends' pure parts: socketcand lines, error-frame mapping,
// the shared queues (node filter, overflow, flush, off-bus refusal), and the
// loop statistics behind UNIT_DIAG. The sockets themselves are exercised by
// tests/sim_can/test_firmware_process.py (sim bus) and the vcan VM harness.
#include <linux/can/error.h>
#include <time.h>

#include <cstring>

#include "check.h"
#include "hal/linux/can_error_map.h"
#include "hal/linux/deadline_loop.h"
#include "hal/linux/linux_can.h"
#include "hal/linux/loop_stats.h"
#include "hal/linux/socketcand_codec.h"

using turbot::hal::CanEvent;
using turbot::hal::CanFrame;
namespace hl = turbot::hal_linux;
namespace sc = turbot::hal_linux::socketcand;

namespace {

sc::Message parse(const char* body) { return sc::parse(body, std::strlen(body)); }

void test_format_send() {
  CanFrame f;
  f.id = 0x0C1;
  f.dlc = 3;
  f.data[0] = 0x00;
  f.data[1] = 0xAB;
  f.data[2] = 0x0F;
  char buf[sc::kMaxSendLine];
  const size_t n = sc::format_send(f, buf, sizeof(buf));
  CHECK(std::strncmp(buf, "< send 0C1 3 00 AB 0F >", n) == 0 && n == 23);
  f.dlc = 0;
  CHECK_EQ(sc::format_send(f, buf, sizeof(buf)), 14u);  // "< send 0C1 0 >"
  CHECK(std::strncmp(buf, "< send 0C1 0 >", 14) == 0);
  f.dlc = 8;
  std::memset(f.data, 0xFF, 8);
  f.id = 0x7FF;
  CHECK_EQ(sc::format_send(f, buf, sizeof(buf)), 38u);  // the longest line fits
  f.id = 0x800;                                         // not an 11-bit identifier
  CHECK_EQ(sc::format_send(f, buf, sizeof(buf)), 0u);
  f.id = 0x100;
  f.dlc = 9;
  CHECK_EQ(sc::format_send(f, buf, sizeof(buf)), 0u);
}

void test_parse_frames_and_errors() {
  sc::Message m = parse("frame 2C1 1797169099.666353 0102030405060708");
  CHECK(m.kind == sc::Kind::kFrame);
  CHECK_EQ(m.frame.id, 0x2C1u);
  CHECK_EQ(m.frame.dlc, 8);
  CHECK_EQ(m.frame.data[7], 8);
  m = parse("frame 000 1.000000 ");  // DLC 0 as socketcand writes it
  CHECK(m.kind == sc::Kind::kFrame && m.frame.id == 0 && m.frame.dlc == 0);
  m = parse("frame 000 1.000000");
  CHECK(m.kind == sc::Kind::kFrame && m.frame.dlc == 0);
  m = parse("frame 01ABCDE0 1.000000 01");
  CHECK(m.kind == sc::Kind::kExtended);
  CHECK(parse("frame 2C1 1.0 0102030").kind == sc::Kind::kMalformed);             // odd hex
  CHECK(parse("frame 2C1 1.0 010203040506070809").kind == sc::Kind::kMalformed);  // 9 bytes
  CHECK(parse("frame 800 1.0 01").kind == sc::Kind::kMalformed);
  CHECK(parse("frame XYZ 1.0 01").kind == sc::Kind::kMalformed);
  CHECK(parse("frame").kind == sc::Kind::kMalformed);
  m = parse("error 040 1.000000 0000000000000000");
  CHECK(m.kind == sc::Kind::kError && m.err_class == CAN_ERR_BUSOFF);
  m = parse("error 004 1.000000 0020000000008300");
  CHECK(m.kind == sc::Kind::kError && m.err_class == CAN_ERR_CRTL);
  CHECK_EQ(m.err_data[1], CAN_ERR_CRTL_TX_PASSIVE);
  CHECK_EQ(m.err_data[6], 0x83);
  m = parse("error 088 1.000000");  // socketcand proper: no data bytes
  CHECK(m.kind == sc::Kind::kError && m.err_class == (CAN_ERR_PROT | CAN_ERR_BUSERROR));
  CHECK(parse("hi").kind == sc::Kind::kHi);
  CHECK(parse("ok").kind == sc::Kind::kOk);
  m = parse("nak unknown bus 'x'");
  CHECK(m.kind == sc::Kind::kNak && m.text_len == 15 && std::strncmp(m.text, "unknown", 7) == 0);
  CHECK(parse("stats {}").kind == sc::Kind::kOther);
}

void test_message_framing() {
  const char buf[] = "junk< hi >< frame 2C1 1.0 01 ><partial";
  size_t len = sizeof(buf) - 1;
  const char* body = nullptr;
  size_t body_len = 0;
  size_t skipped = 0;
  size_t used = sc::next_message(buf, len, &body, &body_len, &skipped);
  CHECK_EQ(skipped, 4u);
  CHECK(body != nullptr && body_len == 2 && std::strncmp(body, "hi", 2) == 0);
  size_t pos = used;
  used = sc::next_message(buf + pos, len - pos, &body, &body_len);
  CHECK(body != nullptr && std::strncmp(body, "frame 2C1 1.0 01", body_len) == 0);
  pos += used;
  used = sc::next_message(buf + pos, len - pos, &body, &body_len);
  CHECK(body == nullptr && used == 0);  // incomplete: wait for more
  used = sc::next_message("garbage", 7, &body, &body_len);
  CHECK(body == nullptr && used == 7);  // no '<' at all: dropped
}

void test_error_frame_mapping() {
  const uint8_t none[8] = {};
  CanEvent ev[hl::kMaxEventsPerErrorFrame];
  CHECK_EQ(hl::map_error_frame(CAN_ERR_BUSOFF, none, ev), 1);
  CHECK(ev[0] == CanEvent::kBusOff);
  CHECK_EQ(hl::map_error_frame(CAN_ERR_RESTARTED, none, ev), 1);
  CHECK(ev[0] == CanEvent::kBusRecovered);
  uint8_t passive[8] = {};
  passive[1] = CAN_ERR_CRTL_RX_PASSIVE;
  CHECK_EQ(hl::map_error_frame(CAN_ERR_CRTL, passive, ev), 1);
  CHECK(ev[0] == CanEvent::kErrorPassive);
  uint8_t overflow[8] = {};
  overflow[1] = CAN_ERR_CRTL_RX_OVERFLOW;
  CHECK_EQ(hl::map_error_frame(CAN_ERR_CRTL, overflow, ev), 1);
  CHECK(ev[0] == CanEvent::kRxOverflow);
  uint8_t active[8] = {};
  active[1] = CAN_ERR_CRTL_ACTIVE;  // back to error active: a state, not a fault
  CHECK_EQ(hl::map_error_frame(CAN_ERR_CRTL, active, ev), 0);
  CHECK_EQ(hl::map_error_frame(CAN_ERR_LOSTARB, none, ev), 0);
  CHECK_EQ(hl::map_error_frame(CAN_ERR_PROT | CAN_ERR_BUSERROR, none, ev), 1);  // one event
  CHECK(ev[0] == CanEvent::kErrorFrame);
  CHECK_EQ(hl::map_error_frame(CAN_ERR_ACK, none, ev), 1);
  // several classes at once: bus-off first, then the rest
  CHECK_EQ(hl::map_error_frame(CAN_ERR_PROT | CAN_ERR_BUSOFF | CAN_ERR_CRTL, passive, ev), 3);
  CHECK(ev[0] == CanEvent::kBusOff && ev[1] == CanEvent::kErrorPassive &&
        ev[2] == CanEvent::kErrorFrame);
}

// A backend with no OS behind it: the test plays the OS.
class FakeCan final : public hl::LinuxCan {
 public:
  explicit FakeCan(uint8_t node) : LinuxCan(node) {}
  void service(uint64_t) override {}
  void flush(uint64_t) override {
    CanFrame f;
    while (!tx_.empty()) {
      tx_.pop(f);
      ++counters_.tx_frames;
    }
  }
  bool online() const override { return tx_enabled(); }
  const char* describe() const override { return "fake"; }
  void from_bus(const CanFrame& f) { deliver(f); }
  void event(CanEvent e) { report(e); }
  void set_online(bool on) { set_tx_enabled(on); }
};

CanFrame frame(uint32_t id) {
  CanFrame f;
  f.id = id;
  f.dlc = 1;
  return f;
}

void test_node_filter() {
  FakeCan can(5);
  can.set_online(true);
  can.from_bus(frame(0x000));           // ESTOP to every node
  can.from_bus(frame(0x005));           // ESTOP to node 5
  can.from_bus(frame((3u << 6) | 5u));  // CONFIG_SETPOINT_SEG1 for node 5
  can.from_bus(frame((3u << 6) | 1u));  // ... for node 1: not ours
  can.from_bus(frame(0x001));           // ESTOP to node 1: not ours
  CanFrame f;
  uint32_t got[4] = {};
  int n = 0;
  while (can.receive(f) && n < 4) got[n++] = f.id;
  CHECK_EQ(n, 3);
  CHECK(got[0] == 0x000 && got[1] == 0x005 && got[2] == ((3u << 6) | 5u));
  CHECK_EQ(can.counters().rx_filtered, 2u);
}

void test_rx_overflow_reports_once_per_burst() {
  FakeCan can(1);
  for (size_t i = 0; i < hl::LinuxCan::kRxCapacity + 10; ++i) can.from_bus(frame(0x0C1));
  CHECK_EQ(can.counters().rx_overflow, 10u);
  CHECK(can.poll_event() == CanEvent::kRxOverflow);
  CHECK(can.poll_event() == CanEvent::kNone);  // one event for the burst
  CanFrame f;
  CHECK(can.receive(f));
  can.from_bus(frame(0x0C1));  // fits again
  can.from_bus(frame(0x0C1));  // a new burst
  CHECK(can.poll_event() == CanEvent::kRxOverflow);
}

void test_tx_queue_flush_and_off_bus() {
  FakeCan can(1);
  CHECK(!can.send(frame(0x2C1)));  // not open yet: refused, counted
  can.set_online(true);
  for (size_t i = 0; i < hl::LinuxCan::kTxCapacity; ++i) CHECK(can.send(frame(0x2C1)));
  CHECK(!can.send(frame(0x2C1)));  // short queue: full
  CHECK_EQ(can.counters().tx_refused, 2u);
  can.flush_tx();  // e-stop: nothing queued goes out
  CHECK_EQ(can.counters().tx_flushed, hl::LinuxCan::kTxCapacity);
  can.flush(0);
  CHECK_EQ(can.counters().tx_frames, 0u);
  CHECK(can.send(frame(0x2C1)));
  CHECK(can.send(frame(0x301)));
  can.set_online(false);  // bus-off / link lost: queued frames are dropped too
  CHECK_EQ(can.tx_queued(), 0u);
  CHECK(!can.send(frame(0x2C1)));
  CanFrame bad = frame(0x2C1);
  bad.dlc = 9;
  can.set_online(true);
  CHECK(!can.send(bad));
  can.event(CanEvent::kBusOff);
  can.event(CanEvent::kBusRecovered);
  CHECK(can.poll_event() == CanEvent::kBusOff);
  CHECK(can.poll_event() == CanEvent::kBusRecovered);
  CHECK_EQ(can.counters().bus_off, 1u);
  CHECK_EQ(can.counters().recovered, 1u);
}

void test_jitter_window() {
  hl::JitterWindow w;
  w.set_length(100);
  for (int i = 0; i < 100; ++i) w.add(static_cast<uint32_t>(i), false);  // 0..99 us
  turbot::core::LoopStats s = w.stats();
  CHECK_EQ(s.jitter_us_max, 99u);
  CHECK_EQ(s.jitter_us_p99, 98u);  // 99 of 100 samples are <= 98
  CHECK_EQ(s.missed_deadlines, 0u);
  w.add(1500, true);  // evicts the 0, one missed deadline in the window
  s = w.stats();
  CHECK_EQ(s.jitter_us_max, 1500u);
  CHECK_EQ(s.jitter_us_p99, 99u);
  CHECK_EQ(s.missed_deadlines, 1u);
  for (int i = 0; i < 100; ++i) w.add(10, false);  // the spike leaves the window
  s = w.stats();
  CHECK_EQ(s.jitter_us_max, 10u);
  CHECK_EQ(s.jitter_us_p99, 10u);
  CHECK_EQ(s.missed_deadlines, 0u);
  w.add(5000, false);  // beyond the histogram: max exact, p99 saturates
  w.set_length(10);    // a new diag period restarts the window
  CHECK_EQ(w.stats().jitter_us_max, 0u);
  w.set_length(5000);  // clamped to the capacity
  CHECK_EQ(w.length(), hl::JitterWindow::kMaxTicks);
}

void test_histogram() {
  hl::Histogram h;
  for (uint32_t i = 1; i <= 1000; ++i) h.add(i);
  CHECK_EQ(h.percentile(0.5), 500u);
  CHECK_EQ(h.percentile(0.99), 990u);
  CHECK_EQ(h.max(), 1000u);
  CHECK_NEAR(h.mean(), 500.5, 1e-9);
  h.add(100000);  // saturated bin, exact max
  CHECK_EQ(h.max(), 100000u);
}

void test_deadline_loop_counts_a_missed_deadline_without_catching_up() {
  hl::DeadlineLoop loop(1000);
  loop.start();
  hl::TickTiming t;
  CHECK(loop.wait(t, nullptr));
  CHECK(t.periods == 1);
  // Overrun this tick by 3.5 periods: the next tick starts after at least
  // two more deadlines have passed.
  timespec ts{0, 3500000};
  nanosleep(&ts, nullptr);
  CHECK(loop.wait(t, nullptr));
  CHECK(t.missed);
  CHECK(t.skipped >= 2);
  CHECK(t.lateness_us >= 2500);
  const uint64_t skipped = t.skipped;
  // The following deadline is back on the grid after the overrun, not one
  // of the skipped ones: the next wait sleeps (no burst), and the plant is
  // told how many periods passed.
  CHECK(loop.wait(t, nullptr));
  CHECK_EQ(t.periods, skipped + 1);
  CHECK(loop.missed() >= 1u);  // a loaded machine may add more, never fewer
  CHECK(loop.skipped() >= skipped);
  CHECK_EQ(loop.ticks(), 3u);
}

}  // namespace

int main() {
  test_format_send();
  test_parse_frames_and_errors();
  test_message_framing();
  test_error_frame_mapping();
  test_node_filter();
  test_rx_overflow_reports_once_per_burst();
  test_tx_queue_flush_and_off_bus();
  test_jitter_window();
  test_histogram();
  test_deadline_loop_counts_a_missed_deadline_without_catching_up();
  return check::finish("test_hal_linux_backends");
}
