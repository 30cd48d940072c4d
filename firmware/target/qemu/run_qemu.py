#!/usr/bin/env python3
"""Run one semihosting image on QEMU's mps2-an386 (Cortex-M4F) and judge it.

    run_qemu.py [--timeout S] [--icount] [--qemu PATH] IMAGE.elf

The image's output is passed through. A test passes only if QEMU exits with
status 0 (the image's exit status through semihosting SYS_EXIT_EXTENDED) AND
the output holds exactly one harness summary "<suite>: N passed, 0 failed"
with N > 0 (firmware/tests/check.h): a crash, a hang (killed after the
timeout), a missing summary or a test that checked nothing all fail.
``--bench`` accepts any image that exits 0 (no summary needed).

Exit status: 0 pass, 1 fail, 2 QEMU missing or not startable (never a skip).
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys

SUMMARY = re.compile(r"^(?P<suite>\S.*): (?P<passed>\d+) passed, (?P<failed>\d+) failed\s*$", re.M)


def qemu_command(qemu: str, image: str, icount: bool) -> list[str]:
    cmd = [
        qemu,
        "-M",
        "mps2-an386",
        "-cpu",
        "cortex-m4",
        "-nographic",
        "-monitor",
        "none",
        "-serial",
        "none",
        "-semihosting-config",
        "enable=on,target=native",
        "-kernel",
        image,
    ]
    if icount:
        # One instruction = 2^0 ns of virtual time: deterministic, and the
        # virtual clock (SysTick) counts instructions.
        cmd += ["-icount", "shift=0,align=off,sleep=off"]
    return cmd


def run(image: str, timeout_s: float, icount: bool, qemu: str | None) -> tuple[int, str, bool]:
    """(status, output, infrastructure_error): status is QEMU's exit status (the image's)."""
    exe = qemu or os.environ.get("TURBOT_QEMU_ARM") or shutil.which("qemu-system-arm")
    if not exe:
        return 2, "run_qemu: qemu-system-arm not found (apt-get install qemu-system-arm)\n", True
    if not os.path.isfile(image):
        return 2, f"run_qemu: no such image: {image}\n", True
    try:
        proc = subprocess.run(
            qemu_command(exe, image, icount),
            stdin=subprocess.DEVNULL,
            capture_output=True,
            timeout=timeout_s,
        )
    except subprocess.TimeoutExpired as exc:
        out = (exc.stdout or b"").decode(errors="replace")
        return 1, out + f"\nrun_qemu: TIMEOUT after {timeout_s:g} s (hung or far too slow)\n", False
    except OSError as exc:
        return 2, f"run_qemu: cannot start {exe}: {exc}\n", True
    out = proc.stdout.decode(errors="replace") + proc.stderr.decode(errors="replace")
    return proc.returncode, out, False


_LOCKUP_SP = re.compile(r"Lockup.*?R13=(?P<sp>[0-9a-f]{8})", re.S)


def judge(status: int, output: str, bench: bool) -> tuple[bool, str]:
    lockup = _LOCKUP_SP.search(output)
    if lockup and int(lockup["sp"], 16) < 0x20000000:
        # The stack sits at the bottom of RAM (ld/sections.ld): an overflow
        # faults below 0x20000000 and the fault cannot even stack its frame.
        return False, f"stack overflow (sp=0x{lockup['sp']} below RAM), CPU lockup"
    if status != 0:
        return False, f"exit status {status}"
    if bench:
        return True, "exit status 0"
    summaries = list(SUMMARY.finditer(output))
    if len(summaries) != 1:
        return False, f"expected one 'N passed, N failed' summary, found {len(summaries)}"
    s = summaries[0]
    passed, failed = int(s["passed"]), int(s["failed"])
    if failed != 0:
        return False, f"{failed} check(s) failed"
    if passed == 0:
        return False, "no check ran"
    return True, f"{passed} passed on the Cortex-M4F"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("image")
    ap.add_argument("--timeout", type=float, default=120.0, help="seconds (default 120)")
    ap.add_argument("--icount", action="store_true", help="deterministic -icount shift=0")
    ap.add_argument("--bench", action="store_true", help="no harness summary required")
    ap.add_argument("--qemu", help="qemu-system-arm to use (default: $TURBOT_QEMU_ARM or PATH)")
    args = ap.parse_args()
    status, output, infrastructure = run(args.image, args.timeout, args.icount, args.qemu)
    sys.stdout.write(output)
    if infrastructure:
        return 2
    ok, why = judge(status, output, args.bench)
    name = os.path.basename(args.image)
    print(f"run_qemu: {name}: {'PASS' if ok else 'FAIL'} ({why})")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
