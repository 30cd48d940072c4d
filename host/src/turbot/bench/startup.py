"""CLI start-up: ``run() -> dict[str, float]`` (seconds, medians of 5, warm cache).

Keys: ``cli.startup_s_version`` (``turbot --version``), ``cli.startup_s_estop``
(``turbot estop`` with no bus configured: python-can is imported and the bus
refused, exit code NO_BUS) and ``cli.startup_s_median``, the larger of the two
(the goal: a person reaching for the e-stop does not wait for imports).

Each command runs in a fresh interpreter (the installed ``turbot`` script next
to this Python, else ``python -m turbot.cli``), once untimed to warm the disk
cache, then five times; wall time from spawn to exit.
"""

from __future__ import annotations

import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from turbot.exitcodes import ExitCode

RUNS = 5


def turbot_command() -> list[str]:
    script = Path(sys.executable).with_name("turbot")
    return [str(script)] if script.is_file() else [sys.executable, "-m", "turbot.cli"]


def _median_s(argv: list[str], expect: int, cwd: str, env: dict[str, str]) -> float:
    times = []
    for i in range(RUNS + 1):
        t0 = time.perf_counter()
        proc = subprocess.run(argv, cwd=cwd, env=env, capture_output=True, text=True, check=False)
        dt = time.perf_counter() - t0
        if proc.returncode != expect:
            raise RuntimeError(
                f"{' '.join(argv)} exited {proc.returncode}, not {expect}: {proc.stderr.strip()}"
            )
        if i:  # the first run only warms the cache
            times.append(dt)
    return statistics.median(times)


def run() -> dict[str, float]:
    turbot = turbot_command()
    with tempfile.TemporaryDirectory(prefix="turbot-startup-") as home:
        # No python-can configuration anywhere (environment, ~/.canrc, ./can.ini):
        # estop meets no bus and says so.
        env = {k: v for k, v in os.environ.items() if not k.startswith("CAN_")}
        env["HOME"] = home
        version = _median_s([*turbot, "--version"], int(ExitCode.OK), home, env)
        estop = _median_s([*turbot, "estop"], int(ExitCode.NO_BUS), home, env)
    figures = {
        "cli.startup_s_version": round(version, 4),
        "cli.startup_s_estop": round(estop, 4),
        "cli.startup_s_median": round(max(version, estop), 4),
    }
    for key, value in figures.items():
        print(f"{key} = {value:g}")
    return figures
