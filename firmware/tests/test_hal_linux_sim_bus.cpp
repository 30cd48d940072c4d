// The sim bus backend against a scripted server on a loopback socket: the
// handshake, frames both ways, the node filter, error frames as events, a lost
// server (kBusOff) and the reconnection (kBusRecovered), and flush_tx() under
// backpressure never leaving half a line on the stream. The real server is
// exercised with turbot-fw by tests/sim_can/test_firmware_process.py.
#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cstring>
#include <string>
#include <thread>

#include "check.h"
#include "hal/linux/sim_bus_can.h"

using turbot::hal::CanEvent;
using turbot::hal::CanFrame;
using turbot::hal_linux::LinuxCan;
using turbot::hal_linux::SimBusCan;

namespace {

int listen_any(uint16_t* port) {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  const int one = 1;
  setsockopt(fd, SOL_SOCKET, SO_REUSEADDR, &one, sizeof(one));
  sockaddr_in sa{};
  sa.sin_family = AF_INET;
  sa.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  bind(fd, reinterpret_cast<sockaddr*>(&sa), sizeof(sa));
  listen(fd, 4);
  socklen_t len = sizeof(sa);
  getsockname(fd, reinterpret_cast<sockaddr*>(&sa), &len);
  *port = ntohs(sa.sin_port);
  return fd;
}

void put(int fd, const char* text) {
  const ssize_t n = write(fd, text, std::strlen(text));
  (void)n;
}

// Reads until `want` has been seen (or 2 s pass); returns what was read.
std::string read_until(int fd, const char* want) {
  std::string got;
  char buf[4096];
  for (int i = 0; i < 200 && got.find(want) == std::string::npos; ++i) {
    pollfd p{fd, POLLIN, 0};
    if (poll(&p, 1, 10) <= 0) continue;
    const ssize_t n = read(fd, buf, sizeof(buf));
    if (n <= 0) break;
    got.append(buf, static_cast<size_t>(n));
  }
  return got;
}

// The server side of the handshake, as sim_can does it.
int serve_handshake(int lfd, std::string* seen) {
  const int fd = accept(lfd, nullptr, nullptr);
  put(fd, "< hi >");
  *seen = read_until(fd, "< open simcan0 >");
  put(fd, "< ok >");
  *seen += read_until(fd, "< rawmode >");
  put(fd, "< ok >");
  return fd;
}

uint64_t now_us() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<uint64_t>(ts.tv_sec) * 1000000u + static_cast<uint64_t>(ts.tv_nsec) / 1000u;
}

// Runs service() until pred() holds (or ~1 s).
template <typename Pred>
bool service_until(SimBusCan& can, Pred pred, uint64_t clock_offset_us = 0) {
  for (int i = 0; i < 1000; ++i) {
    can.service(now_us() + clock_offset_us);
    if (pred()) return true;
    usleep(1000);
  }
  return false;
}

void test_refused_connection_is_a_clear_error() {
  uint16_t port = 0;
  const int lfd = listen_any(&port);
  close(lfd);  // nobody listens there now
  SimBusCan can(1);
  char err[256] = {};
  CHECK(!can.open("127.0.0.1", port, "simcan0", "t", 500, err, sizeof(err)));
  CHECK(std::strstr(err, "connection refused") != nullptr);
  CHECK(!can.online());
}

void test_server_refusing_the_bus_name() {
  uint16_t port = 0;
  const int lfd = listen_any(&port);
  std::thread server([&] {
    const int fd = accept(lfd, nullptr, nullptr);
    put(fd, "< hi >");
    read_until(fd, "< open vcan0 >");
    put(fd, "< nak unknown bus 'vcan0'; this server serves 'simcan0' >");
    usleep(100000);
    close(fd);
  });
  SimBusCan can(1);
  char err[256] = {};
  CHECK(!can.open("127.0.0.1", port, "vcan0", "t", 1000, err, sizeof(err)));
  CHECK(std::strstr(err, "unknown bus") != nullptr);
  server.join();
  close(lfd);
}

void test_frames_events_loss_and_reconnection() {
  uint16_t port = 0;
  const int lfd = listen_any(&port);
  int fd = -1;
  std::string seen;
  std::thread server([&] { fd = serve_handshake(lfd, &seen); });
  SimBusCan can(1);
  char err[256] = {};
  const bool opened = can.open("127.0.0.1", port, "simcan0", "turbot-fw-1", 2000, err, sizeof(err));
  server.join();
  CHECK(opened);
  CHECK(can.online());
  CHECK(seen.find("< open simcan0 >") != std::string::npos);
  // rawmode and the name extension go out together
  CHECK(seen.find("< rawmode >< name turbot-fw-1 >") != std::string::npos);
  put(fd, "< ok >");  // the name's answer

  // From the bus: ours, another node's, an ESTOP to all, an extended frame,
  // a DLC-0 frame, garbage, and error frames.
  put(fd,
      "< frame 0C1 1.000000 0102030405060708 >< frame 0C2 1.000000 01 >"
      "< frame 000 1.000000 00 >< frame 000000C1 1.0 01 >< frame 081 1.000000  >"
      "xx< frame 0C1 1.0 0 >< error 088 1.000000 0000020800000000 >"
      "< error 004 1.000000 0020000000008300 >");
  CanFrame f;
  CHECK(
      service_until(can, [&] { return can.rx_queued() >= 3 && can.counters().error_frames >= 2; }));
  CHECK(can.receive(f) && f.id == 0x0C1 && f.dlc == 8 && f.data[7] == 8);
  CHECK(can.receive(f) && f.id == 0x000 && f.dlc == 1);
  CHECK(can.receive(f) && f.id == 0x081 && f.dlc == 0);
  CHECK(!can.receive(f));
  CHECK_EQ(can.counters().rx_filtered, 2u);   // node 2's frame, the extended one
  CHECK_EQ(can.counters().rx_malformed, 1u);  // "0" is not a byte
  CHECK(can.poll_event() == CanEvent::kErrorFrame);
  CHECK(can.poll_event() == CanEvent::kErrorPassive);
  CHECK(can.poll_event() == CanEvent::kNone);

  // To the bus.
  CanFrame out;
  out.id = 0x2C1;
  out.dlc = 2;
  out.data[0] = 0xAB;
  out.data[1] = 0x01;
  CHECK(can.send(out));
  can.flush(now_us());
  CHECK(read_until(fd, "< send 2C1 2 AB 01 >").find("< send 2C1 2 AB 01 >") != std::string::npos);

  // Bus-off announced by the server: sending stops until the restart.
  put(fd, "< error 040 2.000000 0000000000000000 >");
  CHECK(service_until(can, [&] { return !can.online(); }));
  CHECK(can.poll_event() == CanEvent::kBusOff);
  CHECK(!can.send(out));
  put(fd, "< error 100 2.100000 0000000000000000 >");
  CHECK(service_until(can, [&] { return can.online(); }));
  CHECK(can.poll_event() == CanEvent::kBusRecovered);

  // The server goes away: kBusOff, then reconnection on the retry period.
  close(fd);
  CHECK(service_until(can, [&] { return !can.online(); }));
  CHECK(can.poll_event() == CanEvent::kBusOff);
  CHECK(!can.send(out));  // refused while disconnected
  std::thread again([&] { fd = serve_handshake(lfd, &seen); });
  const bool back = service_until(
      can, [&] { return can.online(); }, LinuxCan::kRetryPeriodUs);
  again.join();
  CHECK(back);
  CHECK(can.poll_event() == CanEvent::kBusRecovered);
  CHECK_EQ(can.reconnects(), 1u);
  CHECK(can.send(out));
  can.flush(now_us());
  CHECK(read_until(fd, "< send 2C1 2 AB 01 >").find("< send 2C1 2 AB 01 >") != std::string::npos);
  close(fd);
  close(lfd);
}

void test_flush_tx_under_backpressure_keeps_the_stream_whole() {
  uint16_t port = 0;
  const int lfd = listen_any(&port);
  int fd = -1;
  std::string seen;
  std::thread server([&] { fd = serve_handshake(lfd, &seen); });
  SimBusCan can(1);
  char err[256] = {};
  const bool opened = can.open("127.0.0.1", port, "simcan0", "", 2000, err, sizeof(err));
  server.join();
  CHECK(opened);
  // The server stops reading: fill the socket until frames back up here.
  CanFrame f;
  f.id = 0x2C1;
  f.dlc = 8;
  std::memset(f.data, 0x5A, 8);
  int rounds = 0;
  while (can.tx_queued() == 0 && rounds < 200000) {
    for (size_t i = 0; i < LinuxCan::kTxCapacity; ++i) can.send(f);
    can.flush(now_us());
    ++rounds;
  }
  CHECK(can.tx_queued() > 0);
  can.flush_tx();  // e-stop
  CHECK_EQ(can.tx_queued(), 0u);
  CHECK(can.counters().tx_flushed > 0);
  // Then a marker frame; drain the server side: only whole lines, ending
  // with the marker once the backlog is through.
  CanFrame marker;
  marker.id = 0x001;
  marker.dlc = 1;
  marker.data[0] = 0x77;
  std::string all;
  char buf[65536];
  bool marker_sent = false;
  for (int i = 0; i < 20000; ++i) {
    pollfd p{fd, POLLIN, 0};
    if (poll(&p, 1, 1) > 0) {
      const ssize_t n = read(fd, buf, sizeof(buf));
      if (n > 0) all.append(buf, static_cast<size_t>(n));
    }
    if (!marker_sent && can.send(marker)) marker_sent = true;
    can.flush(now_us());
    if (all.find("< send 001 1 77 >") != std::string::npos) break;
  }
  CHECK(marker_sent);
  const size_t at = all.find("< send 001 1 77 >");
  CHECK(at != std::string::npos);
  // Every message before the marker is a complete frame line.
  size_t pos = 0;
  int lines = 0;
  bool whole = true;
  while (pos < at) {
    const size_t end = all.find('>', pos);
    if (end == std::string::npos || all.compare(pos, 2, "< ") != 0) {
      whole = false;
      break;
    }
    whole = whole && all.compare(pos, end + 1 - pos, "< send 2C1 8 5A 5A 5A 5A 5A 5A 5A 5A >") == 0;
    pos = end + 1;
    ++lines;
  }
  CHECK(whole && pos == at);
  CHECK(lines > 0);
  close(fd);
  close(lfd);
}

}  // namespace

int main() {
  test_refused_connection_is_a_clear_error();
  test_server_refusing_the_bus_name();
  test_frames_events_loss_and_reconnection();
  test_flush_tx_under_backpressure_keeps_the_stream_whole();
  return check::finish("test_hal_linux_sim_bus");
}
