"""Short atheris runs of every host harness (host/fuzz/atheris_*.py): no finding.

Each harness runs for TURBOT_ATHERIS_SECONDS (default 12 s; four harnesses,
~60 s in all with start-up) from its committed seed corpus, new inputs in a temporary
directory. A finding is an exception other than the documented error type
of the code under test, or a broken invariant; its reproducer is kept in the
test's tmp_path. Figures as ``fuzz.host_<name>.execs N`` (pytest -s).
Longer runs: host/fuzz/run.sh [SECONDS]; all fuzzers: `turbot bench`.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from turbot.bench import fuzzing

ATHERIS_HARNESSES = ("codec", "supervisor", "udp_master", "files")  # = host/fuzz/atheris_*.py
SECONDS = float(os.environ.get("TURBOT_ATHERIS_SECONDS", "12"))


def test_every_harness_is_listed(atheris_ready: Path) -> None:
    found = {p.stem.removeprefix("atheris_") for p in atheris_ready.glob("atheris_*.py")}
    assert found == set(ATHERIS_HARNESSES)
    for name in ATHERIS_HARNESSES:
        assert any((atheris_ready / "corpus" / name).iterdir()), f"empty seed corpus {name}"


@pytest.mark.parametrize("name", ATHERIS_HARNESSES)
def test_atheris_harness_runs_without_finding(
    name: str, atheris_ready: Path, tmp_path: Path
) -> None:
    run = fuzzing.run_host_harness(atheris_ready / f"atheris_{name}.py", SECONDS, tmp_path)
    print(f"fuzz.host_{name}.execs {run.execs}\nfuzz.host_{name}.crashes {run.crashes}")
    assert run.crashes == 0, f"{name}: finding {run.artifacts}:\n{run.log[-6000:]}"
    # The seeds ran and the fuzzer went on from them (not stuck at start-up).
    assert run.execs > 100, f"{name}: only {run.execs} inputs executed:\n{run.log[-2000:]}"
