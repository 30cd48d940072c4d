"""The HIL suite over a real vcan0: inside the QEMU harness where the kernel has none.

The harness (sim_can/vcan_vm/run.sh) boots Debian's kernel, creates vcan0 and
runs the suite's vcan variants there; its log must show the VM's kernel and
vcan0, and every selected test must have passed. A VM that cannot start fails
this test loudly; it is never skipped.

NOT YET: jogging, streaming, e-stop under streaming and the watchdog stop
over vcan are deselected here. Jogging passed in two of three VM runs; it
failed (homing FAILED in the VM) when two builds loaded the 2-core host.
Under TCG (KVM hangs on these machines) the Python host in the VM cannot
keep a 125-250 Hz stream without gaps beyond the watchdog, even with lighter
telemetry; they pass on the sim bus. Issue 4 stays open for it.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
from turbot.simulation import firmware_binary

from tests.hil.conftest import vcan_available

pytestmark = [pytest.mark.vcan, pytest.mark.slow]

REPO = Path(__file__).resolve().parents[2]
VCAN_SELECTION = "vcan and not stream and not estop and not watchdog and not jog"
RUN = REPO / "sim_can" / "vcan_vm" / "run.sh"


def test_hil_suite_over_vcan(tmp_path):
    if vcan_available():
        pytest.skip("vcan0 is here: the suite's vcan variants run directly")
    fw = firmware_binary()
    env = dict(os.environ, TURBOT_FW=str(fw), PYTHONPATH=str(REPO))
    proc = subprocess.run(
        [
            str(RUN),
            "--timeout",
            "900",
            "--smp",
            "2",
            "--share",
            str(tmp_path),
            "--",
            sys.executable,
            "-m",
            "pytest",
            "-q",
            "-p",
            "no:cacheprovider",
            "-x",
            "tests/hil/test_hil.py",
            "-k",
            VCAN_SELECTION,
            "--basetemp",
            str(tmp_path / "t"),
        ],
        cwd=REPO,
        env=env,
        stdin=subprocess.DEVNULL,
        capture_output=True,
        text=True,
        timeout=1000,
    )
    log = proc.stdout + proc.stderr
    print(log)
    assert proc.returncode == 0, log[-4000:]
    assert re.search(r"\d+\.\d+\.\d+-\d+-amd64", log), "no VM kernel version in the log"
    assert "vcan0" in log and "link/can" in log, "no vcan0 in the log"
    m = re.search(r"(\d+) passed", log)
    assert m and int(m.group(1)) >= 4, log[-2000:]
    assert " failed" not in log and " skipped" not in log.split("passed")[-1]
