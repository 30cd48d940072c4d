"""Every finding of the host fuzzing, kept: host/fuzz/regressions/<harness>/<input>.

Two ways: each stored input replayed through its atheris harness (the exact
reproducer; needs atheris), and the documented behaviour asserted directly on
the code that crashed (no atheris needed). The inputs, and how each was found
(atheris, or review while writing the harness), are in host/fuzz/README.md.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from turbot import trajectories
from turbot.bench import fuzzing
from turbot.exitcodes import ExitCode
from turbot.protocol import Codec
from turbot.supervisor import NodeState, Supervisor

REGRESSIONS = Path(__file__).resolve().parents[2] / "host" / "fuzz" / "regressions"
INPUTS = sorted(REGRESSIONS.glob("*/*"))


@pytest.mark.parametrize("path", INPUTS, ids=[f"{p.parent.name}/{p.name}" for p in INPUTS])
def test_stored_input_replays_clean(path: Path, atheris_ready: Path) -> None:
    harness = atheris_ready / f"atheris_{path.parent.name}.py"
    res = subprocess.run(
        [sys.executable, str(harness), str(path)],
        capture_output=True,
        text=True,
        check=False,
        timeout=60,
        env={**os.environ, **fuzzing.host_env()},
    )
    assert res.returncode == 0, res.stderr[-3000:]
    assert "Uncaught Python exception" not in res.stderr


def _frame(name: str) -> tuple[int, bytes]:
    """(identifier, payload) of a stored input, mapped as atheris_supervisor.py does."""
    data = (REGRESSIONS / "supervisor" / name).read_bytes()
    raw = data[0] | data[1] << 8
    return (raw & 0x7FF if raw & 0x800 else (raw & 0x7C0) | 1), data[2:]


def _supervisor() -> Supervisor:
    return Supervisor(bus=None, node_id=1, heartbeat_hz=0.0)  # type: ignore[arg-type]


def test_heartbeat_with_unknown_state_is_counted_not_raised() -> None:
    sup = _supervisor()
    frame_id, data = _frame("heartbeat-state-103")
    assert Codec().decode(frame_id, data).signals["state"] == 103
    sup.handle(frame_id, data, 1.0)
    assert sup.rx_errors == 1 and sup.status.state is None
    # A good heartbeat after it still lands (the check rejects only bad states).
    fid, data = Codec().encode(
        "UNIT_HEARTBEAT",
        {"state": 3, "fault_code": 0, "homed_mask": 1023, "latched_faults": 0, "uptime_s": 1.0},
    )
    sup.handle(fid, data, 2.0)
    assert sup.status.state is NodeState.READY and sup.rx_errors == 1


def test_joint_status_beyond_joint_count_is_counted_not_raised() -> None:
    sup = _supervisor()
    frame_id, data = _frame("joint-status-index-11")
    assert Codec().decode(frame_id, data).signals["joint_index"] == 11
    sup.handle(frame_id, data, 1.0)
    assert sup.rx_errors == 1 and sup.telemetry.joint_n == 0


@pytest.mark.parametrize(
    "name",
    [
        "trajectory-csv-not-utf8",
        "trajectory-json-no-points",
        "trajectory-json-int-beyond-float",
        "trajectory-json-deep-nesting",
    ],
)
def test_bad_trajectory_files_raise_trajectory_error(name: str, tmp_path: Path) -> None:
    data = (REGRESSIONS / "files" / name).read_bytes()
    path = tmp_path / ("t.csv" if data[0] == 1 else "t.json")
    path.write_bytes(data[1:])
    with pytest.raises(trajectories.TrajectoryError, match=str(path)):
        trajectories.load(path)


@pytest.mark.parametrize("name", ["config-restore-int-beyond-float", "config-restore-deep-nesting"])
def test_bad_dump_is_one_line_file_error(name: str, tmp_path: Path) -> None:
    path = tmp_path / "dump.json"
    path.write_bytes((REGRESSIONS / "files" / name).read_bytes()[1:])
    res = subprocess.run(
        [sys.executable, "-m", "turbot.cli", "config", "restore", str(path)],
        capture_output=True,
        text=True,
        check=False,
        timeout=60,
        env={**os.environ, **fuzzing.host_env()},
    )
    assert res.returncode == ExitCode.FILE_ERROR, res.stderr
    assert "not a parameter dump" in res.stderr and "Traceback" not in res.stderr
