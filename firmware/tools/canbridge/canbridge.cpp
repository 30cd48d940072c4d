// turbot-canbridge: joins a SocketCAN interface (vcan0 in the QEMU harness)
// to a sim_can bus server, frame for frame, in both directions.
//
// Why it exists: the build machines' kernel has no CAN, so the real vcan0
// lives in a QEMU/TCG guest, where Python runs 20-25x slower than on the host
// and cannot stream 250 Hz setpoints. The bridge lets the host's Python stay
// native: host python-can -> sim_can server (host) -> TCP through QEMU user
// networking -> this bridge (guest) -> vcan0 -> turbot-fw's own SocketCAN
// backend, and back. Every frame the unit sends or receives crosses the real
// vcan0, where candump sees it.
//
// It reuses both Linux CAN backends of turbot-fw as they are, so it carries
// exactly what the firmware would see through them:
//   - frames whose identifier addresses node --node-id (low 6 bits) and id 0
//     (ESTOP to every node): the HIL bus has one unit, so that is all traffic;
//   - data frames only: error frames become bus events in each backend and are
//     counted, not forwarded (a bus-off of the sim bus is not a bus-off of
//     vcan0).
// A frame the destination cannot take yet (queue full, socket buffer full)
// waits here and is retried on the next pass; nothing is dropped silently.
// It sleeps in poll() on both sockets and passes frames on as they arrive:
// the latency it adds is one wake-up of this process per hop.
//
// Exit: SIGINT/SIGTERM, or with --exit-on-disconnect once the sim server
// closes the connection after it was open (the HIL harness ends a run that
// way). Prints one JSON line of counters on exit.

#include <poll.h>
#include <signal.h>
#include <time.h>

#include <cerrno>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>

#include "hal/linux/linux_clock.h"
#include "hal/linux/sim_bus_can.h"
#include "hal/linux/socket_can.h"

namespace {

volatile std::sig_atomic_t g_stop = 0;
void on_signal(int) { g_stop = 1; }

struct Options {
  char ifname[16] = "vcan0";
  char host[64] = {};
  uint16_t port = 0;
  char bus[32] = "simcan0";
  uint8_t node_id = 1;
  long connect_timeout_s = 120;
  bool exit_on_disconnect = false;
};

bool parse_long(const char* text, long lo, long hi, long* out) {
  char* end = nullptr;
  errno = 0;
  const long v = std::strtol(text, &end, 10);
  if (errno != 0 || end == text || *end != '\0' || v < lo || v > hi) return false;
  *out = v;
  return true;
}

// HOST:PORT[:BUS]
bool parse_sim(const char* spec, Options& opt) {
  char buf[128];
  if (std::strlen(spec) >= sizeof(buf)) return false;
  std::memcpy(buf, spec, std::strlen(spec) + 1);
  char* port = std::strchr(buf, ':');
  if (port == nullptr || port == buf) return false;
  *port++ = '\0';
  char* bus = std::strchr(port, ':');
  if (bus != nullptr) *bus++ = '\0';
  long p = 0;
  if (!parse_long(port, 1, 65535, &p)) return false;
  if (std::strlen(buf) >= sizeof(opt.host)) return false;
  if (bus != nullptr && (*bus == '\0' || std::strlen(bus) >= sizeof(opt.bus))) return false;
  std::memcpy(opt.host, buf, std::strlen(buf) + 1);
  opt.port = static_cast<uint16_t>(p);
  if (bus != nullptr) std::memcpy(opt.bus, bus, std::strlen(bus) + 1);
  return true;
}

int usage(const char* argv0, const char* why) {
  if (why != nullptr) std::fprintf(stderr, "turbot-canbridge: %s\n", why);
  std::fprintf(stderr,
               "usage: %s --sim HOST:PORT[:BUS] [--can IFNAME] [--node-id N]\n"
               "          [--connect-timeout-s N] [--exit-on-disconnect]\n",
               argv0);
  return 2;
}

// Moves what src received into dst's TX queue. A frame dst refuses is kept
// in held and offered first next time, so order is kept and nothing is lost.
uint64_t pump(turbot::hal_linux::LinuxCan& src, turbot::hal_linux::LinuxCan& dst,
              turbot::hal::CanFrame& held, bool& holding) {
  uint64_t moved = 0;
  for (;;) {
    if (!holding) {
      if (!src.receive(held)) break;
      holding = true;
    }
    if (!dst.send(held)) break;
    holding = false;
    ++moved;
  }
  return moved;
}

}  // namespace

int main(int argc, char** argv) {
  using turbot::hal_linux::MonotonicClock;
  using turbot::hal_linux::SimBusCan;
  using turbot::hal_linux::SocketCan;
  Options opt;
  for (int i = 1; i < argc; ++i) {
    const char* a = argv[i];
    const char* v = (i + 1 < argc) ? argv[i + 1] : nullptr;
    long n = 0;
    if (std::strcmp(a, "--exit-on-disconnect") == 0) {
      opt.exit_on_disconnect = true;
      continue;
    }
    if (v == nullptr) return usage(argv[0], "missing option value");
    ++i;
    if (std::strcmp(a, "--sim") == 0) {
      if (!parse_sim(v, opt)) return usage(argv[0], "--sim HOST:PORT[:BUS] (numeric host)");
    } else if (std::strcmp(a, "--can") == 0) {
      if (*v == '\0' || std::strlen(v) >= sizeof(opt.ifname)) return usage(argv[0], "--can name");
      std::memcpy(opt.ifname, v, std::strlen(v) + 1);
    } else if (std::strcmp(a, "--node-id") == 0) {
      if (!parse_long(v, 1, 63, &n)) return usage(argv[0], "--node-id must be 1..63");
      opt.node_id = static_cast<uint8_t>(n);
    } else if (std::strcmp(a, "--connect-timeout-s") == 0) {
      if (!parse_long(v, 1, 3600, &n)) return usage(argv[0], "--connect-timeout-s 1..3600");
      opt.connect_timeout_s = n;
    } else {
      return usage(argv[0], "unknown option");
    }
  }
  if (opt.port == 0) return usage(argv[0], "--sim is required");

  struct sigaction sa {};
  sa.sa_handler = on_signal;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
  signal(SIGPIPE, SIG_IGN);

  char err[192];
  SocketCan can(opt.node_id);
  if (!can.open(opt.ifname, err, sizeof(err))) {
    std::fprintf(stderr, "turbot-canbridge: %s\n", err);
    return 1;
  }
  // The server may come up after the bridge (the harness starts them side by
  // side): retry the connection until the timeout, then fail with the reason.
  MonotonicClock clock;
  SimBusCan sim(opt.node_id);
  const uint64_t give_up_us =
      clock.now_us() + static_cast<uint64_t>(opt.connect_timeout_s) * 1000000u;
  while (!sim.open(opt.host, opt.port, opt.bus, "turbot-canbridge", 2000, err, sizeof(err))) {
    if (g_stop || clock.now_us() > give_up_us) {
      std::fprintf(stderr, "turbot-canbridge: cannot reach the sim bus: %s\n", err);
      return 1;
    }
    const timespec pause{0, 100 * 1000 * 1000};
    nanosleep(&pause, nullptr);
  }
  std::printf("turbot-canbridge: %s <-> %s (node %u)\n", can.describe(), sim.describe(),
              static_cast<unsigned>(opt.node_id));
  std::fflush(stdout);

  turbot::hal::CanFrame to_sim_held, to_can_held;
  bool to_sim_holding = false, to_can_holding = false;
  uint64_t to_sim = 0, to_can = 0, passes = 0;
  const char* why = "signal";
  while (!g_stop) {
    const uint64_t now = clock.now_us();
    can.service(now);
    sim.service(now);
    if (opt.exit_on_disconnect && !sim.online()) {
      why = "sim bus server closed the connection";
      break;
    }
    // Two rounds: frames a full TX queue refused go out after the first flush.
    for (int round = 0; round < 2; ++round) {
      to_sim += pump(can, sim, to_sim_held, to_sim_holding);
      to_can += pump(sim, can, to_can_held, to_can_holding);
      sim.flush(now);
      can.flush(now);
    }
    (void)can.poll_event();  // bus events are counted by the backends
    (void)sim.poll_event();
    ++passes;
    // Sleep until a frame arrives or a destination can take what waits. The
    // cap keeps the backends' reconnect timers and the exit check running.
    pollfd fds[2];
    nfds_t n = 0;
    if (can.fd() >= 0) {
      const bool waits = to_can_holding || can.tx_queued() > 0;
      fds[n++] = {can.fd(), static_cast<short>(POLLIN | (waits ? POLLOUT : 0)), 0};
    }
    if (sim.fd() >= 0) {
      const bool waits = to_sim_holding || sim.tx_backlog();
      fds[n++] = {sim.fd(), static_cast<short>(POLLIN | (waits ? POLLOUT : 0)), 0};
    }
    poll(fds, n, sim.online() && can.online() ? 100 : 10);
  }
  const auto& c = can.counters();
  const auto& s = sim.counters();
  std::printf(
      "{\"bridge_exit\": \"%s\", \"to_sim\": %llu, \"to_can\": %llu, \"passes\": %llu, "
      "\"can_rx_overflow\": %llu, \"sim_rx_overflow\": %llu, \"can_tx_refused\": %llu, "
      "\"sim_tx_refused\": %llu, \"can_error_frames\": %llu, \"kernel_drops\": %u, "
      "\"held_at_exit\": %d}\n",
      why, static_cast<unsigned long long>(to_sim), static_cast<unsigned long long>(to_can),
      static_cast<unsigned long long>(passes), static_cast<unsigned long long>(c.rx_overflow),
      static_cast<unsigned long long>(s.rx_overflow), static_cast<unsigned long long>(c.tx_refused),
      static_cast<unsigned long long>(s.tx_refused),
      static_cast<unsigned long long>(c.error_frames), can.kernel_drops(),
      static_cast<int>(to_sim_holding) + static_cast<int>(to_can_holding));
  return 0;
}
