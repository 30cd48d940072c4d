"""Shared set-up of the fuzz and static-analysis tests: the libFuzzer build.

The harnesses are a standalone clang project (firmware/fuzz/CMakeLists.txt),
built once per session into $TURBOT_FUZZ_BUILD (default <repo>/build-fuzz).
A missing clang, libFuzzer runtime or cppcheck FAILS these tests (CI installs
clang, libclang-rt-14-dev and cppcheck); they never skip.
"""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
FUZZ_SRC = REPO / "firmware" / "fuzz"
FUZZERS = ("fuzz_frames", "fuzz_param_store", "fuzz_decode")


def fuzz_build_dir() -> Path:
    return Path(os.environ.get("TURBOT_FUZZ_BUILD", str(REPO / "build-fuzz")))


@pytest.fixture(scope="session")
def fuzz_build() -> Path:
    """Configure (if needed) and build the fuzzers; fail loudly if the tools are missing."""
    for tool in ("clang", "clang++", "cmake", "ninja"):
        if shutil.which(tool) is None:
            pytest.fail(f"{tool} not found: install clang libclang-rt-14-dev cmake ninja-build")
    build = fuzz_build_dir()
    if not (build / "build.ninja").exists():
        cfg = subprocess.run(
            [
                "cmake", "-S", str(FUZZ_SRC), "-B", str(build), "-G", "Ninja",
                "-DCMAKE_C_COMPILER=clang", "-DCMAKE_CXX_COMPILER=clang++",
            ],
            capture_output=True, text=True, check=False,
        )  # fmt: skip
        if cfg.returncode != 0:
            pytest.fail(f"configuring the fuzz build failed:\n{cfg.stdout}\n{cfg.stderr}")
    res = subprocess.run(
        ["cmake", "--build", str(build), "-j2"], capture_output=True, text=True, check=False
    )
    if res.returncode != 0:
        # The usual cause: libclang_rt.fuzzer-x86_64.a missing (libclang-rt-14-dev).
        pytest.fail(f"building the fuzzers failed:\n{res.stdout[-4000:]}\n{res.stderr[-2000:]}")
    for name in FUZZERS:
        assert (build / name).is_file(), name
    return build


# --- atheris (the host's decoding): tests/fuzz/test_atheris*.py -------------------
HOST_FUZZ = REPO / "host" / "fuzz"


@pytest.fixture(scope="session")
def atheris_ready() -> Path:
    """host/fuzz, once atheris is importable; a missing atheris FAILS (dev extra)."""
    import importlib.util

    if importlib.util.find_spec("atheris") is None:
        pytest.fail("atheris is not installed: pip install -e 'host[dev]' (atheris 3.0.0)")
    return HOST_FUZZ
