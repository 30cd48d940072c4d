"""tests/conftest.py turns a skip for a firmware that is not built into a
failure, and leaves every other skip alone."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

TESTS = Path(__file__).resolve().parents[1]


def _run(tmp_path: Path, body: str) -> subprocess.CompletedProcess[str]:
    (tmp_path / "test_case.py").write_text(body)
    env = dict(os.environ, PYTHONPATH=str(TESTS))
    argv = [sys.executable, "-m", "pytest", "-q", "-p", "conftest", "-p", "no:cacheprovider"]
    argv += ["-c", os.devnull, "--rootdir", str(tmp_path), "test_case.py"]
    return subprocess.run(
        argv,
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
    )


def test_module_skip_for_a_missing_sil_library_fails(tmp_path: Path) -> None:
    p = _run(
        tmp_path,
        "import pytest\n"
        "pytest.skip('SIL library not built: nope.so', allow_module_level=True)\n"
        "def test_x():\n    pass\n",
    )
    assert p.returncode != 0 and "1 error" in p.stdout, p.stdout
    assert "build the firmware first" in p.stdout


def test_test_skip_for_a_missing_firmware_fails(tmp_path: Path) -> None:
    p = _run(
        tmp_path,
        "import pytest\ndef test_x():\n    pytest.skip('turbot-fw not built: nope')\n",
    )
    assert p.returncode == 1 and "1 failed" in p.stdout, p.stdout


def test_other_skips_stay_skips(tmp_path: Path) -> None:
    p = _run(tmp_path, "import pytest\ndef test_x():\n    pytest.skip('not on this platform')\n")
    assert p.returncode == 0 and "1 skipped" in p.stdout, p.stdout
