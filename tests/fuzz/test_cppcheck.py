"""cppcheck over the firmware (firmware/fuzz/cppcheck.sh) must report nothing.

Also proves the check is live: a planted out-of-bounds write is reported with
exit 1, every suppression carries a reason, and none is stale (each one
still matches a finding when the list is not applied).
"""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
SCRIPT = REPO / "firmware" / "fuzz" / "cppcheck.sh"
SUPPRESSIONS = REPO / "firmware" / "cppcheck.suppressions"


def _cppcheck(env: dict[str, str] | None = None) -> subprocess.CompletedProcess[str]:
    if shutil.which("cppcheck") is None:
        pytest.fail("cppcheck not found: apt-get install cppcheck")
    return subprocess.run(
        [str(SCRIPT)],
        capture_output=True,
        text=True,
        check=False,
        timeout=600,
        env={**os.environ, **(env or {})},
        cwd=REPO,
    )


def _entries() -> list[tuple[str, list[str]]]:
    """(suppression, the comment block right above it) for each entry; a blank
    line ends a block, so the file's header never counts as an entry's reason."""
    out, comment = [], []
    for line in SUPPRESSIONS.read_text().splitlines():
        s = line.strip()
        if s.startswith("#"):
            comment.append(s)
        elif s:
            out.append((s, comment))
            comment = []
        else:
            comment = []
    return out


def test_firmware_is_cppcheck_clean() -> None:
    res = _cppcheck()
    assert res.returncode == 0, f"cppcheck findings:\n{res.stdout}\n{res.stderr}"
    assert res.stderr.strip() == "", res.stderr


def test_planted_bug_is_reported(tmp_path: Path) -> None:
    bad = tmp_path / "planted.cpp"
    bad.write_text("int planted() {\n  int a[4] = {};\n  a[4] = 1;\n  return a[0];\n}\n")
    res = _cppcheck({"CPPCHECK_PATHS": str(bad)})
    assert res.returncode == 1, res.stdout + res.stderr
    assert "planted.cpp:3:" in res.stderr and "arrayIndexOutOfBounds" in res.stderr, res.stderr


def test_every_suppression_has_a_reason() -> None:
    entries = _entries()
    assert entries, "no suppressions parsed"
    for entry, comment in entries:
        words = " ".join(comment).split()
        assert len(words) >= 8, f"suppression {entry!r} needs a comment saying why"
        assert entry.count(":") >= 1, f"{entry!r}: suppress id:file, never a bare id"


def test_no_suppression_is_stale(tmp_path: Path) -> None:
    empty = tmp_path / "none.suppressions"
    empty.write_text("")
    res = _cppcheck({"CPPCHECK_SUPPRESSIONS": str(empty)})
    for entry, _ in _entries():
        check_id, path = entry.split(":")[:2]
        assert any(
            line.startswith(path + ":") and f":{check_id}:" in line
            for line in res.stderr.splitlines()
        ), f"suppression {entry!r} no longer matches a finding: remove it"
