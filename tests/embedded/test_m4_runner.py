"""How the QEMU runner judges a test image (firmware/target/qemu/run_qemu.py).

A target test passes only on exit status 0 AND exactly one "N passed, 0 failed" summary with
N > 0; a crash, a hang, a missing summary or a test that checked nothing fails. No QEMU
needed: these are the rules themselves.
"""

from __future__ import annotations

from pathlib import Path

import m4_support  # noqa: F401  (puts the runner on sys.path)
import run_qemu


def test_pass_needs_status_zero_and_one_summary() -> None:
    ok, why = run_qemu.judge(0, "x\ntest_core_pid: 20 passed, 0 failed\n", bench=False)
    assert ok, why
    assert "20 passed" in why


def test_failed_checks_fail_even_with_status_zero() -> None:
    ok, why = run_qemu.judge(0, "test_core_pid: 19 passed, 1 failed\n", bench=False)
    assert not ok
    assert "1 check(s) failed" in why


def test_nonzero_status_fails_even_with_a_clean_summary() -> None:
    ok, why = run_qemu.judge(134, "t: 3 passed, 0 failed\nFATAL: abort\n", bench=False)
    assert not ok
    assert "134" in why


def test_missing_duplicate_or_empty_summary_fails() -> None:
    assert not run_qemu.judge(0, "nothing printed\n", bench=False)[0]
    assert not run_qemu.judge(0, "a: 1 passed, 0 failed\nb: 1 passed, 0 failed\n", False)[0]
    ok, why = run_qemu.judge(0, "t: 0 passed, 0 failed\n", bench=False)
    assert not ok
    assert "no check ran" in why


def test_lockup_below_ram_is_reported_as_stack_overflow() -> None:
    out = "qemu: fatal: Lockup: can't escalate 3 to HardFault\nR12=0 R13=1fffee90 R14=000010b1\n"
    ok, why = run_qemu.judge(-6, out, bench=False)
    assert not ok
    assert "stack overflow" in why


def test_bench_needs_only_status_zero() -> None:
    assert run_qemu.judge(0, "m4.tick_instructions=1\n", bench=True)[0]
    assert not run_qemu.judge(1, "m4.tick_instructions=1\n", bench=True)[0]


def test_missing_qemu_is_an_infrastructure_failure(tmp_path: Path) -> None:
    image = tmp_path / "x.elf"
    image.write_bytes(b"\x7fELF")
    status, out, infra = run_qemu.run(str(image), 1.0, False, "/nonexistent/qemu-system-arm")
    assert (status, infra) == (2, True)
    assert "cannot start" in out
