"""Short libFuzzer runs of every firmware harness: no crash, inputs executed.

Each fuzzer runs for TURBOT_FUZZ_SECONDS (default 20 s) from the committed
seed corpus, writing new inputs to a temporary directory (the committed
corpus is never modified). The figures for `turbot bench` are printed as
``fuzz.execs_<name> N`` / ``fuzz.crashes_<name> N`` (see with ``pytest -s``).
Longer runs: firmware/fuzz/run.sh [SECONDS].
"""

from __future__ import annotations

import os
import re
import subprocess
from pathlib import Path

import pytest

FUZZ_SRC = Path(__file__).resolve().parents[2] / "firmware" / "fuzz"
FUZZERS = ("fuzz_frames", "fuzz_param_store", "fuzz_decode")  # as in conftest.py
SECONDS = int(os.environ.get("TURBOT_FUZZ_SECONDS", "20"))
_STAT = re.compile(r"^stat::number_of_executed_units:\s*(\d+)\s*$", re.MULTILINE)
# ASan/UBSan/libFuzzer announce every finding with one of these.
_FINDING = re.compile(r"ERROR: (AddressSanitizer|UndefinedBehaviorSanitizer|libFuzzer)|"
                      r"runtime error:|SUMMARY: |deadly signal")  # fmt: skip


def _run(binary: Path, args: list[str], env: dict[str, str] | None = None):
    return subprocess.run(
        [str(binary), *args],
        capture_output=True,
        text=True,
        check=False,
        timeout=SECONDS + 120,
        env={**os.environ, **(env or {})},
    )


@pytest.mark.parametrize("name", FUZZERS)
def test_fuzzer_runs_without_crash(name: str, fuzz_build: Path, tmp_path: Path) -> None:
    seeds = FUZZ_SRC / "corpus" / name
    assert any(seeds.iterdir()), f"empty seed corpus {seeds}"
    work = tmp_path / "work"
    work.mkdir()
    res = _run(
        fuzz_build / name,
        [
            f"-max_total_time={SECONDS}",
            "-print_final_stats=1",
            "-timeout=10",
            f"-artifact_prefix={tmp_path}/crash-",
            str(work),
            str(seeds),
        ],
    )
    log = res.stdout + res.stderr
    crashes = sorted(p.name for p in tmp_path.glob("crash-*"))
    finding = _FINDING.search(log)
    stats = _STAT.findall(log)
    execs = int(stats[-1]) if stats else 0
    print(f"fuzz.execs_{name} {execs}")
    print(f"fuzz.crashes_{name} {len(crashes) + (1 if res.returncode else 0)}")
    assert res.returncode == 0 and not crashes and finding is None, (
        f"{name} found a problem (exit {res.returncode}, artifacts {crashes}):\n{log[-6000:]}"
    )
    assert execs > 0, f"{name}: no final stats line or no inputs executed:\n{log[-2000:]}"
    # New coverage was found from the seeds: the harness is wired to the core.
    assert any(work.iterdir()), f"{name} added no input in {SECONDS} s"


def test_frames_seed_corpus_reaches_deep_states(fuzz_build: Path) -> None:
    """Replaying the seeds runs inputs from PREOP, READY and ENABLED (the homing
    prefix works) and drives the unit into ESTOP and FAULT: the invariants are
    checked where they bite, not only on a unit that refuses everything."""
    res = _run(
        fuzz_build / "fuzz_frames",
        ["-runs=0", str(FUZZ_SRC / "corpus" / "fuzz_frames")],
        env={"TURBOT_FUZZ_TRACE": "1"},
    )
    assert res.returncode == 0, res.stderr[-4000:]
    pairs = {tuple(map(int, m)) for m in re.findall(r"start=(\d+) end=(\d+)", res.stdout)}
    starts = {s for s, _ in pairs}
    ends = {e for _, e in pairs}
    preop, ready, enabled, fault, estop = 1, 3, 4, 5, 6  # NodeState (UNIT_HEARTBEAT.state)
    assert {preop, ready, enabled} <= starts, pairs
    assert {enabled, fault, estop} <= ends, pairs
