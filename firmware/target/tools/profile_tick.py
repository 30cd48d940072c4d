#!/usr/bin/env python3
"""Where Unit::tick() spends its instructions on the Cortex-M4F.

    profile_tick.py [--build DIR] [--top N]

Runs turbot-bench-profile.elf (the tick bench with a SysTick sampling
interrupt every 1000 instructions, QEMU -icount shift=0: deterministic) and
maps the sampled PCs to functions with arm-none-eabi-nm. Prints the share of
the tick per function, most expensive first.
"""

from __future__ import annotations

import argparse
import bisect
import re
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "qemu"))
import run_qemu  # noqa: E402

SAMPLE = re.compile(r"^profile pc=0x(?P<pc>[0-9a-f]+) n=(?P<n>\d+)$", re.M)
SUMMARY = re.compile(
    r"^profile samples=(?P<s>\d+) period_instructions=(?P<p>\d+) ticks=(?P<t>\d+)", re.M
)


def symbols(elf: Path, nm: str) -> tuple[list[int], list[tuple[int, int, str]]]:
    out = subprocess.run(
        [nm, "-C", "-S", "--defined-only", str(elf)], capture_output=True, text=True, check=True
    ).stdout
    funcs = []
    for line in out.splitlines():
        parts = line.split(maxsplit=3)
        if len(parts) == 4 and parts[2] in "tTwW":
            funcs.append((int(parts[0], 16) & ~1, int(parts[1], 16), parts[3]))
    funcs.sort()
    return [f[0] for f in funcs], funcs


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--build", type=Path, default=Path("build-m4"))
    ap.add_argument("--top", type=int, default=25)
    ap.add_argument("--nm", default="arm-none-eabi-nm")
    args = ap.parse_args()
    elf = args.build / "firmware/target/bench/turbot-bench-profile.elf"
    status, output, _ = run_qemu.run(str(elf), 900.0, True, None)
    summary = SUMMARY.search(output)
    if status != 0 or not summary:
        sys.stdout.write(output[-2000:])
        print("profile_tick: the profiling bench failed", file=sys.stderr)
        return 1
    starts, funcs = symbols(elf, args.nm)
    per_func: dict[str, int] = {}
    for m in SAMPLE.finditer(output):
        pc, n = int(m["pc"], 16) & ~1, int(m["n"])
        i = bisect.bisect_right(starts, pc) - 1
        name = "?"
        if i >= 0 and pc < funcs[i][0] + max(funcs[i][1], 2):
            name = funcs[i][2]
        per_func[name] = per_func.get(name, 0) + n
    total = int(summary["s"])
    period = int(summary["p"])
    ticks = int(summary["t"])
    print(
        f"{total} samples, 1 per {period} instructions, over {ticks} ticks "
        f"(~{total * period / ticks:.0f} instructions per tick)"
    )
    for name, n in sorted(per_func.items(), key=lambda kv: -kv[1])[: args.top]:
        print(f"{100.0 * n / total:6.2f} %  {n * period / ticks:9.0f} instr/tick  {name}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
