"""Fixtures for the HIL suite: the real turbot-fw on the sim bus or on vcan0.

`unit` is parametrised over the two transports, with the same tests and the
same criteria. The vcan variant puts turbot-fw on a real vcan0 (its SocketCAN
backend) with candump capturing it:
  - natively where this kernel has a vcan0 (the host uses python-can's
    socketcan interface on it);
  - otherwise in the QEMU harness (sim_can/vcan_vm, one VM per test): only
    C++ runs in the guest (turbot-fw, candump, turbot-canbridge) and the host
    stays native, reaching vcan0 through a sim bus server on this machine
    that the bridge joins over QEMU user networking (sim_can/vcan_vm/vm_unit.py).
    A VM that cannot start, or a guest run that does not end cleanly, is an
    error of the test, never a skip or a pass; so is any frame the bridge
    lost. QEMU runs at nice -10 (sim_can/vcan_vm/README.md says why).
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import can
import pytest
from turbot.realtime import fifo_while
from turbot.simulation import SimulatedUnit, firmware_binary
from turbot.supervisor import Supervisor

from sim_can.vcan_vm.vm_unit import VmResult, VmUnit, firmware_loop_summary

VCAN = os.environ.get("TURBOT_VCAN", "vcan0")


def vcan_available() -> bool:
    return Path(f"/sys/class/net/{VCAN}").exists()


@dataclass
class UnitUnderTest:
    transport: str
    bus_kwargs: dict[str, Any]
    sup: Supervisor
    capture: Path | None = None
    stream_hz: float = 250.0


def _start_vcan_firmware(tmp: Path) -> tuple[subprocess.Popen, subprocess.Popen | None, Path]:
    fw = subprocess.Popen(
        [str(firmware_binary()), "--bus", f"socketcan:{VCAN}", "--node-id", "1"],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    capture = tmp / "candump.log"
    dump = None
    if shutil.which("candump"):
        dump = subprocess.Popen(
            ["candump", "-L", VCAN], stdout=capture.open("w"), stderr=subprocess.DEVNULL
        )
    return fw, dump, capture


# Facts of each VM run, for the session's summary (the CI log shows them).
VM_RUNS: list[tuple[str, VmResult]] = []


def _vm_unit_checked(vm: VmUnit, test_id: str) -> None:
    """End the VM run; any loss on the way between vcan0 and the host fails the test."""
    result = vm.stop()  # raises VmUnitError on a failed or silent guest
    VM_RUNS.append((test_id, result))
    b = result.bridge
    assert b, "the bridge printed no counters:\n" + result.log[-3000:]
    lost = {k: b[k] for k in ("sim_rx_overflow", "kernel_drops", "io_errors") if b[k]}
    assert not lost, f"frames lost in the bridge: {lost}"


# The vcan variant's unit runs in a TCG guest: when the host machine is
# contended (hypervisor steal) the guest's 1 kHz loop can miss half its ticks
# and homing there fails on its time limits (seen: 953 missed in 4.6 s). Such
# a case is re-run up to twice with a fresh VM, each run's guest loop figures
# in the summary; three failures in a row fail. The sim-bus variant is not
# re-run.
VCAN_RERUNS = pytest.mark.flaky(reruns=2, reruns_delay=2)


@pytest.fixture(
    params=["sim", pytest.param("vcan", marks=[pytest.mark.vcan, pytest.mark.slow, VCAN_RERUNS])]
)
def unit(request, tmp_path) -> Iterator[UnitUnderTest]:
    # The host streams from this process: SCHED_FIFO (below turbot-fw's 50 and
    # the bus's 40) where permitted, like the CLI, so a loaded machine does not
    # starve the stream that feeds the unit's 50 ms watchdog.
    with fifo_while():
        yield from _unit(request, tmp_path)


def _unit(request, tmp_path) -> Iterator[UnitUnderTest]:
    if request.param == "vcan" and vcan_available():
        fw, dump, capture = _start_vcan_firmware(tmp_path)
        bus = can.Bus(interface="socketcan", channel=VCAN)
        sup = Supervisor(bus).start()
        try:
            yield UnitUnderTest("vcan", {"interface": "socketcan", "channel": VCAN}, sup, capture)
        finally:
            sup.close()
            bus.shutdown()
            fw.send_signal(signal.SIGTERM)
            fw.communicate(timeout=5)
            if dump is not None:
                time.sleep(0.1)
                dump.terminate()
                dump.wait(timeout=5)
        return
    if request.param == "vcan":
        vm = VmUnit(tmp_path / "vm", firmware_binary()).start()
        bus = can.Bus(**vm.bus_kwargs())
        sup = Supervisor(bus).start()
        try:
            yield UnitUnderTest("vcan", vm.bus_kwargs(), sup, vm.capture)
        finally:
            sup.close()
            bus.shutdown()
            _vm_unit_checked(vm, request.node.name)
        return
    with SimulatedUnit() as sim:
        bus = can.Bus(**sim.bus_kwargs())
        sup = Supervisor(bus).start()
        try:
            yield UnitUnderTest("sim", sim.bus_kwargs(), sup)
        finally:
            sup.close()
            bus.shutdown()


def pytest_terminal_summary(terminalreporter) -> None:
    if not VM_RUNS:
        return
    tr = terminalreporter
    tr.section("HIL over a real vcan0 in the QEMU VM")
    first = VM_RUNS[0][1]
    tr.write_line(f"guest kernel {first.kernel}; vcan0:")
    for line in first.vcan0.splitlines():
        tr.write_line("  " + line.strip())
    for test_id, r in VM_RUNS:
        b = r.bridge
        tr.write_line(
            f"{test_id}: kernel {r.kernel}, bridge {b.get('to_sim')} frames to the host, "
            f"{b.get('to_can')} to vcan0, largest setpoint-group gap arriving "
            f"{b.get('setpoint_group_gap_max_us', 0) / 1000:.1f} ms; "
            f"{firmware_loop_summary(r.fw_stats)}"
        )
