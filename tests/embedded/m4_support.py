"""Paths and tool checks shared by the Cortex-M4F tests (a module, not conftest: the
repository's tests/conftest.py already owns that module name)."""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
TARGET = REPO / "firmware" / "target"
for _p in (TARGET / "qemu", TARGET / "tools"):
    if str(_p) not in sys.path:
        sys.path.insert(0, str(_p))

APT = "gcc-arm-none-eabi libnewlib-arm-none-eabi libstdc++-arm-none-eabi-newlib qemu-system-arm"


def require(*tools: str) -> None:
    """Fail (never skip) when a tool is missing: CI installs them through ./dev.sh."""
    missing = [t for t in tools if shutil.which(t) is None]
    if missing:
        pytest.fail(f"missing {', '.join(missing)}: apt-get install {APT} (./dev.sh does)")
