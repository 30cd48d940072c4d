"""`turbot bench transport`: the real firmware process over the sim bus.

- latency.roundtrip_ms_p50_sim / _p99_sim: the host sends a JOINT_SETPOINT
  (a jog command) and receives the COMMAND_RESULT that the unit sends from
  the tick that applied it: host -> sim bus -> turbot-fw tick -> sim bus ->
  host, measured on the host's monotonic clock (python-can over socketcand).
- loop.jitter_us_p99 / _max, loop.missed_deadlines: turbot-fw's own wake-up
  lateness histogram over `duration_s` (default 60 s) at 1 kHz, from its
  --stats-json at exit, while homed and holding (an idle machine apart from
  the sim bus server and this host).
- bus.load_percent_measured: the sim bus server's busy time while the host
  streams configuration groups at the default 250 Hz with default telemetry,
  beside bus.load_percent_predicted, the budget tool's worst-case figure for
  the same phase (always + streaming).
- latency.roundtrip_ms_p50_vcan / _p99_vcan: the same round trip with
  turbot-fw on a real vcan0 (its SocketCAN backend). Natively where this
  kernel has vcan0 (host python-can socketcan -> vcan0 -> turbot-fw).
  Otherwise in the QEMU harness (vcan_roundtrip(), one VM boot): host
  python-can -> sim bus server here (1 Mbit/s pacing) -> TCP through QEMU
  user networking -> turbot-canbridge in the guest -> vcan0 -> turbot-fw in
  the guest (TCG, emulated CPU) -> back the same way. That figure is the
  harness's path, not what a real vcan0 costs on a CAN kernel.
"""

from __future__ import annotations

import json
import os
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

from turbot.budget import budget, scenarios


def _streaming_load_predicted() -> float:
    return scenarios(budget())["streaming (always + streaming)"]


def _roundtrip_ms(sup, n: int = 200) -> np.ndarray:
    """n jog commands to joint 3's current position; ms from send to COMMAND_RESULT."""
    from turbot.cli.motion import enabled

    rtt = []
    with enabled(sup):
        for _ in range(n):
            target = float(sup.telemetry.latest_position_mm[3])
            t0 = time.perf_counter()
            sup.command(
                "JOINT_SETPOINT",
                {"joint_index": 3, "target_mm": target, "speed_limit_mm_s": 1.0},
            )
            rtt.append(time.perf_counter() - t0)
            time.sleep(0.01)
    return np.asarray(rtt) * 1e3


def vcan_roundtrip(n: int = 200) -> dict[str, float]:
    """Round trip over a real vcan0: natively if this kernel has one, else in the VM."""
    import can

    from turbot.cli.home_cmd import home
    from turbot.simulation import _sim_can, firmware_binary
    from turbot.supervisor import Supervisor

    _sim_can()
    from sim_can.vcan_vm.vm_unit import VmUnit, firmware_loop_summary

    fw = firmware_binary()
    if os.path.exists("/sys/class/net/vcan0"):
        proc = subprocess.Popen(
            [str(fw), "--bus", "socketcan:vcan0", "--node-id", "1"],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        bus, vm, path = can.Bus(interface="socketcan", channel="vcan0"), None, "native"
    else:
        proc = None
        vm = VmUnit(Path(tempfile.mkdtemp(prefix="turbot-bench-vcan-")), fw).start()
        bus, path = can.Bus(**vm.bus_kwargs()), "QEMU/TCG guest via turbot-canbridge"
    sup = Supervisor(bus).start()
    try:
        sup.wait_for_unit(10.0)
        homing = home(sup, list(range(10)), None, timeout_s=30.0, show=False)
        if not all(h["ok"] for h in homing.values()):
            raise RuntimeError(f"homing failed over vcan: {[f.words() for f in sup.faults]}")
        rtt_ms = _roundtrip_ms(sup, n)
    finally:
        sup.close()
        bus.shutdown()
        if proc is not None:
            proc.terminate()
            proc.wait(timeout=5)
        if vm is not None:
            result = vm.stop()
            print(f"vcan path: {path}; guest kernel {result.kernel}", flush=True)
            print(firmware_loop_summary(result.fw_stats), flush=True)
    return {
        "latency.roundtrip_ms_p50_vcan": float(np.percentile(rtt_ms, 50)),
        "latency.roundtrip_ms_p99_vcan": float(np.percentile(rtt_ms, 99)),
    }


def run(out_dir: str = "out/bench", duration_s: float | None = None) -> dict[str, float]:
    import can

    from turbot.cli.home_cmd import home
    from turbot.cli.motion import enabled, measured_configuration
    from turbot.simulation import SimulatedUnit, _sim_can
    from turbot.supervisor import SetpointStreamer, Supervisor

    duration_s = float(os.environ.get("TURBOT_BENCH_LOOP_S", duration_s or 60.0))
    stats_path = tempfile.mktemp(prefix="turbot-fw-stats-", suffix=".json")
    _sim_can()
    from sim_can.control import Client

    figures: dict[str, float] = {}
    with SimulatedUnit(firmware_args=("--stats-json", stats_path)) as unit:
        bus = can.Bus(**unit.bus_kwargs())
        sup = Supervisor(bus).start()
        try:
            sup.wait_for_unit(5.0)
            home(sup, list(range(10)), None, timeout_s=20.0, show=False)
            # Round trip: 200 jog commands to the current position of joint 3.
            rtt_ms = _roundtrip_ms(sup)
            with enabled(sup):
                # Bus load while streaming at the default rate (10 s).
                start = measured_configuration(sup)
                with Client(unit.server.host, unit.server.port) as ctl:
                    ctl.command("stats reset")
                    streamer = SetpointStreamer(sup, 250.0)
                    streamer.run(lambda t: start, duration_s=10.0)
                    snap = ctl.stats()
                sup.node_control("STOP")
            figures["latency.roundtrip_ms_p50_sim"] = float(np.percentile(rtt_ms, 50))
            figures["latency.roundtrip_ms_p99_sim"] = float(np.percentile(rtt_ms, 99))
            figures["bus.load_percent_measured"] = 100.0 * float(snap["load"])
            figures["bus.load_percent_predicted"] = _streaming_load_predicted()
            print(f"holding for {duration_s:g} s to measure the firmware loop", flush=True)
            time.sleep(duration_s)
        finally:
            sup.close()
            bus.shutdown()
    try:
        with open(stats_path) as f:
            stats = json.load(f)
    finally:
        if os.path.exists(stats_path):
            os.unlink(stats_path)
    lateness = stats["lateness_us"]
    figures["loop.jitter_us_p99"] = float(lateness["p99"])
    figures["loop.jitter_us_max"] = float(lateness["max"])
    figures["loop.missed_deadlines"] = float(stats["missed_deadlines"])
    figures["loop.seconds_measured"] = float(stats["duration_s"])
    if os.environ.get("TURBOT_BENCH_VCAN", "1") != "0":
        try:
            figures.update(vcan_roundtrip())
        except Exception as exc:  # the figure is reported missing, with the reason
            print(f"latency.roundtrip_ms_p50_vcan not measured: {exc}", flush=True)
            figures["latency.roundtrip_ms_p50_vcan"] = float("nan")
    return figures
