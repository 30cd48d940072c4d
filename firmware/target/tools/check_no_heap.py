#!/usr/bin/env python3
"""The heap ban of the target images: one list of forbidden symbols, two checks.

1. At link time (CMake, ``--print-wrap-options``): every allocator symbol is
   renamed with ``-Wl,--wrap=SYM``, so any reference to it becomes a reference
   to ``__wrap_SYM``, which nothing defines: the link fails with
   ``undefined reference to `__wrap_malloc'`` naming the calling function.
2. After the link (POST_BUILD, ``check ELF``): the image defines none of the
   forbidden symbols (an allocator compiled into the image itself escapes
   --wrap), and only deleting destructors (``...D0Ev``) branch to the operator
   delete traps of firmware/target/runtime/cxx_support.cpp. A failed check
   deletes the ELF, so the build cannot later look up to date.

Operator delete is the one exception to "undefined": any class with a virtual
destructor (the hal:: interfaces) gets a deleting destructor that references
operator delete although no delete-expression exists; check 2 allows exactly
those callers. Sizes are unsigned int on arm-none-eabi, hence the 'j' in the
mangled names.
"""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
from pathlib import Path

# Allocation entry points of newlib and libstdc++ (size_t = unsigned int).
ALLOCATORS = (
    "malloc",
    "calloc",
    "realloc",
    "reallocf",
    "free",
    "cfree",
    "memalign",
    "aligned_alloc",
    "posix_memalign",
    "valloc",
    "pvalloc",
    "strdup",
    "strndup",
    "_malloc_r",
    "_calloc_r",
    "_realloc_r",
    "_reallocf_r",
    "_free_r",
    "_memalign_r",
    "_valloc_r",
    "_pvalloc_r",
    "_strdup_r",
    "_strndup_r",
    "sbrk",
    "_sbrk",
    "_sbrk_r",
    "_Znwj",  # operator new(size_t)
    "_Znaj",  # operator new[](size_t)
    "_ZnwjRKSt9nothrow_t",
    "_ZnajRKSt9nothrow_t",
    "_ZnwjSt11align_val_t",
    "_ZnajSt11align_val_t",
    "_ZnwjSt11align_val_tRKSt9nothrow_t",
    "_ZnajSt11align_val_tRKSt9nothrow_t",
)

# operator delete / delete[] in every C++17 form: wrapped to traps.
DELETES = (
    "_ZdlPv",
    "_ZdaPv",
    "_ZdlPvj",
    "_ZdaPvj",
    "_ZdlPvRKSt9nothrow_t",
    "_ZdaPvRKSt9nothrow_t",
    "_ZdlPvSt11align_val_t",
    "_ZdaPvSt11align_val_t",
    "_ZdlPvjSt11align_val_t",
    "_ZdaPvjSt11align_val_t",
    "_ZdlPvSt11align_val_tRKSt9nothrow_t",
    "_ZdaPvSt11align_val_tRKSt9nothrow_t",
)

_FUNC = re.compile(r"^[0-9a-f]+ <(?P<name>[^>]+)>:$")
_BRANCH = re.compile(r"\b(bl|blx|b|b\.w|b\.n|beq\.w|bne\.w)\s+[0-9a-f]+ <(?P<target>[^>+]+)")


def wrap_options() -> list[str]:
    return [f"-Wl,--wrap={s}" for s in ALLOCATORS + DELETES]


def check(elf: Path, nm: str, objdump: str) -> list[str]:
    problems = []
    out = subprocess.run([nm, "--defined-only", str(elf)], capture_output=True, text=True)
    if out.returncode != 0:
        return [f"{nm} failed: {out.stderr.strip()}"]
    defined = {line.split()[-1] for line in out.stdout.splitlines() if line.strip()}
    for sym in ALLOCATORS + DELETES:
        if sym in defined:
            problems.append(f"the image defines the allocator symbol {sym}")
    traps = {f"__wrap_{s}" for s in DELETES}
    dis = subprocess.run(
        [objdump, "-d", "--no-show-raw-insn", str(elf)], capture_output=True, text=True
    )
    if dis.returncode != 0:
        return [*problems, f"{objdump} failed: {dis.stderr.strip()}"]
    current = "?"
    for line in dis.stdout.splitlines():
        m = _FUNC.match(line.strip())
        if m:
            current = m.group("name")
            continue
        b = _BRANCH.search(line)
        if b and b.group("target") in traps and not current.endswith("D0Ev"):
            if current in traps:
                continue  # the traps themselves
            problems.append(f"{current} calls operator delete ({b.group('target')[7:]})")
    return problems


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--print-wrap-options", action="store_true")
    ap.add_argument("--nm", default="arm-none-eabi-nm")
    ap.add_argument("--objdump", default="arm-none-eabi-objdump")
    ap.add_argument("elf", nargs="?", type=Path)
    args = ap.parse_args()
    if args.print_wrap_options:
        print(";".join(wrap_options()))
        return 0
    if args.elf is None:
        ap.error("an ELF is required")
    problems = check(args.elf, args.nm, args.objdump)
    if problems:
        for p in problems:
            print(f"check_no_heap: {args.elf.name}: {p}", file=sys.stderr)
        print(
            f"check_no_heap: {args.elf.name}: heap use is forbidden on target; deleting the image",
            file=sys.stderr,
        )
        args.elf.unlink(missing_ok=True)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
