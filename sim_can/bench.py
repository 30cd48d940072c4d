"""Benchmarks of the bus server; they print figures and assert nothing.

    python -m sim_can bench [--what fps,latency,cpu] [--duration 5] [--json FILE]

fps      one node floods 8-byte frames back to back (100 % offered load);
         frames/s seen by a receiving node vs the wire limit for that frame.
latency  8-byte probe frames at 30 % bus load carry their send time; the
         receiver takes send -> deliver on the same CLOCK_MONOTONIC (this
         includes the frame's own time on the wire, ~0.11 ms, shown apart).
cpu      the DBC's default rates (host streaming at 250 Hz, unit status),
         one receiving node; CPU of the server process from /proc.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time

from .bitstream import frame_bits
from .control import Client
from .launch import REPO, ServerProcess, cpu_seconds
from .traffic import FLOOD_ID


def _traffic(port: int, *args: str) -> subprocess.Popen:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(REPO), env.get("PYTHONPATH")]))
    return subprocess.Popen(
        [sys.executable, "-m", "sim_can", "traffic", "--port", str(port), *args],
        env=env,
        cwd=REPO,
        stderr=subprocess.DEVNULL,
    )


def _percentile(sorted_values: list[float], q: float) -> float:
    if not sorted_values:
        return float("nan")
    i = min(int(q * len(sorted_values)), len(sorted_values) - 1)
    return sorted_values[i]


def bench_fps(duration_s: float) -> dict:
    with ServerProcess("--quiet") as srv, Client(srv.host, srv.port).open(name="rx") as rx:
        gen = _traffic(srv.port, "--duration", str(duration_s + 1.0), "flood")
        first = rx.recv(5.0)
        if first is None:
            gen.kill()
            raise RuntimeError("no flood frames arrived")
        t0 = time.monotonic()
        rx.reset_stats()
        cpu0 = cpu_seconds(srv.pid)
        n = 0
        while time.monotonic() - t0 < duration_s:
            if rx.recv(1.0) is not None:
                n += 1
        elapsed = time.monotonic() - t0
        cpu = cpu_seconds(srv.pid) - cpu0
        snap = rx.stats()
        gen.terminate()
        gen.wait()
    bits = frame_bits(FLOOD_ID, bytes([0x55] * 8))
    return {
        "frame_bits": bits,
        "wire_limit_frames_per_s": 1e6 / bits,
        "received_frames_per_s": n / elapsed,
        "server_frames_per_s": snap["frames_per_s"],
        "server_load": snap["load"],
        "server_cpu_pct": 100 * cpu / elapsed,
    }


def bench_latency(duration_s: float, load: float = 0.30) -> dict:
    typical_bits = 115  # an 8-byte frame with typical stuffing
    rate = load * 1e6 / typical_bits
    lat_us: list[float] = []
    wire_us: list[float] = []
    with ServerProcess("--quiet") as srv, Client(srv.host, srv.port).open(name="rx") as rx:
        gen = _traffic(
            srv.port, "--duration", str(duration_s + 0.5), "probe", "--rate-hz", f"{rate}"
        )
        if rx.recv(5.0) is None:
            gen.kill()
            raise RuntimeError("no probe frames arrived")
        rx.reset_stats()
        t0 = time.monotonic()
        while time.monotonic() - t0 < duration_s:
            m = rx.recv(1.0)
            now = time.monotonic_ns()
            if m is None or m.kind != "frame" or len(m.data) != 8:
                continue
            lat_us.append((now - int.from_bytes(m.data, "little")) / 1e3)
            wire_us.append(float(frame_bits(m.can_id, m.data)))
        snap = rx.stats()
        gen.terminate()
        gen.wait()
    lat_us.sort()
    mean_wire = sum(wire_us) / max(len(wire_us), 1)
    return {
        "offered_load": load,
        "measured_load": snap["load"],
        "probes": len(lat_us),
        "latency_us_p50": _percentile(lat_us, 0.50),
        "latency_us_p99": _percentile(lat_us, 0.99),
        "latency_us_max": lat_us[-1] if lat_us else float("nan"),
        "mean_wire_time_us": mean_wire,
        "added_us_p50": _percentile(lat_us, 0.50) - mean_wire,
        "added_us_p99": _percentile(lat_us, 0.99) - mean_wire,
        "server_delivery_lateness_us": snap["lateness_us"],
    }


def bench_cpu(duration_s: float) -> dict:
    with ServerProcess("--quiet") as srv, Client(srv.host, srv.port).open(name="rx") as rx:
        gen = _traffic(srv.port, "--duration", str(duration_s + 2.0), "dbc")
        if rx.recv(5.0) is None:
            gen.kill()
            raise RuntimeError("no DBC traffic arrived")
        time.sleep(0.3)
        rx.reset_stats()
        cpu0 = cpu_seconds(srv.pid)
        t0 = time.monotonic()
        n = 0
        while time.monotonic() - t0 < duration_s:
            if rx.recv(1.0) is not None:
                n += 1
        elapsed = time.monotonic() - t0
        cpu = cpu_seconds(srv.pid) - cpu0
        snap = rx.stats()
        gen.terminate()
        gen.wait()
    return {
        "bus_load": snap["load"],
        "frames_per_s": snap["frames_per_s"],
        "received_frames_per_s": n / elapsed,
        "server_cpu_pct": 100 * cpu / elapsed,
        "delivery_lateness_us": snap["lateness_us"],
    }


def add_parser(sub) -> None:
    p = sub.add_parser("bench", help="measure the server (prints figures)")
    p.add_argument("--what", default="fps,latency,cpu")
    p.add_argument("--duration", type=float, default=5.0)
    p.add_argument("--json", help="also write the figures here")
    p.set_defaults(func=main)


def main(args) -> int:
    results = {}
    for what in args.what.split(","):
        fn = {"fps": bench_fps, "latency": bench_latency, "cpu": bench_cpu}.get(what)
        if fn is None:
            print(f"bench: unknown measurement {what!r}", file=sys.stderr)
            return 2
        results[what] = fn(args.duration)
        print(f"{what}: " + json.dumps(results[what], indent=1), flush=True)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(results, fh, indent=1)
    return 0
