"""Fixtures for the HIL suite: the real turbot-fw on the sim bus or on vcan0.

`unit` is parametrised over the two transports. The vcan variant needs a real
vcan0: it runs where the kernel has one (natively, or inside the QEMU harness
of sim_can/vcan_vm, which tests/hil/test_hil_vcan_vm.py drives); elsewhere it
is deselected, never passed.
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
from turbot.simulation import SimulatedUnit, firmware_binary
from turbot.supervisor import Supervisor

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


# Inside the QEMU harness (TCG, no KVM here) Python runs 20-25x slower: a host
# decoding 2300 telemetry frames/s and streaming 250 Hz saturates its vCPU and
# the unit's 50 ms watchdog rightly fires. The vcan variant tests the
# transport, so it asks the unit (through its own parameters) for lighter
# telemetry and a longer watchdog, and streams at the seed's 125 Hz.
VCAN_PARAMS = {
    "joint_status_period_ms": 50.0,
    "config_status_period_ms": 50.0,
    "watchdog_timeout_ms": 500.0,
    "host_heartbeat_timeout_ms": 3000.0,
}


def _lighten(sup: Supervisor) -> None:
    from turbot.profile import param_by_name

    sup.wait_for_unit(10.0)
    for name, value in VCAN_PARAMS.items():
        sup.param("WRITE", param_by_name(name).id, value, timeout_s=2.0)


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


@pytest.fixture(params=["sim", "vcan"])
def unit(request, tmp_path) -> Iterator[UnitUnderTest]:
    if request.param == "vcan":
        if not vcan_available():
            pytest.skip(
                f"no {VCAN} here: the vcan variant runs inside the QEMU harness "
                "(tests/hil/test_hil_vcan_vm.py)"
            )
        fw, dump, capture = _start_vcan_firmware(tmp_path)
        bus = can.Bus(interface="socketcan", channel=VCAN)
        sup = Supervisor(bus).start()
        try:
            _lighten(sup)
            yield UnitUnderTest(
                "vcan", {"interface": "socketcan", "channel": VCAN}, sup, capture, stream_hz=125.0
            )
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
    with SimulatedUnit() as sim:
        bus = can.Bus(**sim.bus_kwargs())
        sup = Supervisor(bus).start()
        try:
            yield UnitUnderTest("sim", sim.bus_kwargs(), sup)
        finally:
            sup.close()
            bus.shutdown()
