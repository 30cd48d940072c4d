"""turbot-fw's SocketCAN backend on a real vcan0 (run by sim_can/vcan_vm/run.sh).

Observes, and writes to --out as JSON for the host-side test to judge:
  - start-up errors: no such interface, interface down;
  - the kernel filter: frames for another node, extended and RTR frames never
    reach the unit, an ESTOP to this node does;
  - telemetry on vcan0 while running;
  - vcan0 down and up again while running: the backend reopens by itself;
  - SIGTERM: exit 0, statistics written.
Needs root (ip link set) and a vcan0; the harness provides both.
"""

from __future__ import annotations

import argparse
import json
import signal
import socket
import subprocess
import time
from pathlib import Path

import can


def ip(*args: str) -> None:
    subprocess.run(["ip", "link", "set", "vcan0", *args], check=True)


def collect(bus: can.BusABC, seconds: float) -> dict[str, int]:
    counts: dict[str, int] = {}
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        try:
            m = bus.recv(0.05)
        except can.CanError:
            time.sleep(0.05)  # the interface is down: python-can's socket errors too
            continue
        if m is not None and not m.is_error_frame:
            key = f"0x{m.arbitration_id:03X}"
            counts[key] = counts.get(key, 0) + 1
    return counts


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--fw", required=True)
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args()
    out: dict[str, object] = {}

    p = subprocess.run([args.fw, "--bus", "socketcan:vcan9"], capture_output=True, text=True)
    out["missing"] = {"rc": p.returncode, "stderr": p.stderr}
    ip("down")
    p = subprocess.run([args.fw, "--bus", "socketcan:vcan0"], capture_output=True, text=True)
    ip("up")
    out["down"] = {"rc": p.returncode, "stderr": p.stderr}

    stats = args.out.parent / "fw-stats.json"
    fw = subprocess.Popen(
        [args.fw, "--bus", "socketcan:vcan0", "--stats-json", str(stats)],
        stderr=subprocess.PIPE,
        text=True,
    )
    bus = can.Bus(interface="socketcan", channel="vcan0")
    # A Python reader in an emulated guest is slow: a deep receive buffer so
    # that what is counted is what the unit sent, not what this socket lost.
    bus.socket.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
    # Count from the unit's first heartbeat: its start-up is not its rates.
    deadline = time.monotonic() + 10.0
    while time.monotonic() < deadline:
        m = bus.recv(0.1)
        if m is not None and m.arbitration_id == 0x401:
            break
    out["before"] = collect(bus, 1.0)
    for msg in (
        can.Message(arbitration_id=0x0C2, data=bytes(8), is_extended_id=False),  # node 2
        can.Message(arbitration_id=0x0C1, data=bytes(8), is_extended_id=True),  # extended
        can.Message(arbitration_id=0x0C1, is_remote_frame=True, is_extended_id=False),
        can.Message(arbitration_id=0x001, data=b"\x00", is_extended_id=False),  # ESTOP node 1
    ):
        bus.send(msg)
    time.sleep(0.3)
    ip("down")
    time.sleep(0.5)
    out["while_down_alive"] = fw.poll() is None
    ip("up")
    bus.shutdown()
    bus = can.Bus(interface="socketcan", channel="vcan0")
    out["after"] = collect(bus, 1.0)
    bus.shutdown()
    fw.send_signal(signal.SIGTERM)
    _, err = fw.communicate(timeout=10)
    out["rc"] = fw.returncode
    out["stderr"] = err
    out["stats"] = json.loads(stats.read_text())
    args.out.write_text(json.dumps(out, indent=1))
    print(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
