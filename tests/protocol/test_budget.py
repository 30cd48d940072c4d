"""The bus budget is computed from the DBC, with worst-case bit stuffing."""

from __future__ import annotations

import shutil
import subprocess
import sys

import pytest
from turbot._paths import protocol_dir
from turbot.budget import budget, total_pct, worst_case_frame_bits
from turbot.protocol import Codec


def test_worst_case_frame_lengths():
    # Davis et al. 2007: 8-byte standard frame 135 bits, empty frame 55 bits.
    assert worst_case_frame_bits(8) == 135
    assert worst_case_frame_bits(0) == 55
    assert worst_case_frame_bits(1) == 65
    with pytest.raises(ValueError):
        worst_case_frame_bits(9)


def test_default_rates_within_half_the_bus():
    rows = budget()
    assert total_pct(rows) <= 50.0
    by_name = {r.name: r for r in rows}
    js = by_name["JOINT_STATUS"]
    assert js.frames_per_s == pytest.approx(1000.0) and js.load_pct == pytest.approx(13.5)
    # even streaming at the top host rate stays in budget
    assert total_pct(budget(stream_hz=500)) <= 50.0


def test_budget_follows_the_dbc(tmp_path):
    # Double the joint-status rate in a copy of the DBC: the figure must follow.
    dbc = tmp_path / "turbot.dbc"
    text = (protocol_dir() / "turbot.dbc").read_text()
    dbc.write_text(
        text.replace('BA_ "GenMsgCycleTime" BO_ 705 10;', 'BA_ "GenMsgCycleTime" BO_ 705 5;')
    )
    rows = {r.name: r for r in budget(Codec(dbc_path=str(dbc)))}
    assert rows["JOINT_STATUS"].load_pct == pytest.approx(27.0)
    shutil.copy(protocol_dir() / "turbot.dbc", tmp_path / "unchanged.dbc")


def test_cli_prints_total():
    out = subprocess.run(
        [sys.executable, "-m", "turbot.cli", "bus-budget"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    assert "JOINT_STATUS" in out and "within the 50 % budget" in out
    bad = subprocess.run(
        [sys.executable, "-m", "turbot.cli", "bus-budget", "--stream-hz", "0"],
        capture_output=True,
        text=True,
    )
    assert bad.returncode == 2 and "outside" in bad.stderr and "Traceback" not in bad.stderr
