"""The target's heap-free printf (firmware/target/runtime/tiny_printf.cpp) against C's.

Python's ``%`` operator formats like C's printf (exactly, from the binary value), so it is
the reference. The formatter is built for the host with its entry points renamed
(objcopy), fed thousands of (format, value) cases, and must print the same string for each.
Cases stay within its documented exactness: at most 12 significant digits (it is exact to
about 15; the margin keeps a random case from landing within 1e-15 of a decimal tie), no
exact ties.
"""

from __future__ import annotations

import random
import subprocess
from pathlib import Path

import pytest
from m4_support import TARGET, require

HERE = Path(__file__).resolve().parent
RENAMED = ("printf", "vprintf", "snprintf", "vsnprintf", "sprintf", "vsprintf", "puts", "putchar")


@pytest.fixture(scope="module")
def harness(tmp_path_factory: pytest.TempPathFactory) -> Path:
    require("g++", "objcopy")
    d = tmp_path_factory.mktemp("printf")
    inc = f"-I{TARGET}"
    cxx = ["g++", "-std=c++17", "-O2", "-Wall", "-Wextra", "-Werror", "-fno-builtin", inc, "-c"]
    subprocess.run(
        [*cxx, str(TARGET / "runtime/tiny_printf.cpp"), "-o", str(d / "tp.o")], check=True
    )
    redefine = [f"--redefine-sym={s}=tiny_{s}" for s in RENAMED]
    subprocess.run(["objcopy", *redefine, str(d / "tp.o"), str(d / "tiny.o")], check=True)
    subprocess.run([*cxx, str(HERE / "printf_harness.cpp"), "-o", str(d / "h.o")], check=True)
    subprocess.run([*cxx, str(HERE / "semihost_stub.cpp"), "-o", str(d / "s.o")], check=True)
    exe = d / "printf_harness"
    subprocess.run(
        ["g++", str(d / "tiny.o"), str(d / "h.o"), str(d / "s.o"), "-o", str(exe)], check=True
    )
    return exe


def run_cases(exe: Path, cases: list[tuple[str, str, object]]) -> list[str]:
    text = "".join(f"{kind}\t{fmt}\t{repr(v) if kind == 'f' else v}\n" for kind, fmt, v in cases)
    out = subprocess.run([str(exe)], input=text, capture_output=True, text=True, check=True).stdout
    return out.split("\n")[: len(cases)]


def flags(rng: random.Random) -> str:
    return "".join(f for f in "-+ 0#" if rng.random() < 0.2)


def float_cases(rng: random.Random, n: int) -> list[tuple[str, str, object]]:
    cases = []
    for _ in range(n):
        conv = rng.choice("eEfgG")
        width = rng.choice(["", str(rng.randint(1, 24))])
        if conv in "fF":
            mag = rng.randint(-6, 11)
            prec = rng.randint(0, max(0, min(9, 11 - max(mag, 0))))
        else:
            mag = rng.randint(-30, 30)
            prec = rng.randint(0, 11)
        value = rng.uniform(1.0, 10.0) * 10.0**mag * rng.choice((1, -1))
        fmt = f"%{flags(rng)}{width}.{prec}{conv}"
        cases.append(("f", fmt, value))
    return cases


def test_floats_match_c(harness: Path) -> None:
    rng = random.Random(4)
    cases = float_cases(rng, 3000)
    got = run_cases(harness, cases)
    bad = [(f, v, g, f % v) for (_, f, v), g in zip(cases, got, strict=True) if g != f % v]
    assert not bad, f"{len(bad)} mismatches, first: {bad[:5]}"


def test_default_precision_and_specials(harness: Path) -> None:
    values = [0.0, -0.0, 1.0, 0.1, 123456.0, 1e-5, 1e-4, 999999.7e-1, 1e300, 4.9e-324, 2.5e-310]
    cases = [("f", f, v) for v in values for f in ("%g", "%e", "%.9g", "%G", "%10.3e")]
    cases += [("f", "%f", v) for v in (0.0, -0.0, 1.0, 0.1, 123456.0, 1e-5)]
    got = run_cases(harness, cases)
    for (_, f, v), g in zip(cases, got, strict=True):
        assert g == f % v, (f, v)
    specials = run_cases(
        harness,
        [("f", "%f", float("nan")), ("f", "%e", float("inf")), ("f", "%5.1f", float("-inf"))],
    )
    assert specials == ["nan", "inf", " -inf"]


def test_integers_and_strings_match_c(harness: Path) -> None:
    rng = random.Random(5)
    cases: list[tuple[str, str, object]] = []
    for _ in range(2000):
        conv = rng.choice("diuxXo")
        width = rng.choice(["", str(rng.randint(1, 22))])
        prec = rng.choice(["", f".{rng.randint(0, 20)}"])
        if conv in "di":
            kind, value = "i", rng.randint(-(2**63), 2**63 - 1) >> rng.randint(0, 62)
        else:
            kind, value = "u", rng.randint(0, 2**64 - 1) >> rng.randint(0, 63)
        f = flags(rng)
        if conv not in "di":
            # C ignores '+' and ' ' on unsigned conversions; Python's '#o' is '0o'.
            f = f.replace("+", "").replace(" ", "")
            if conv == "o" or value == 0:
                f = f.replace("#", "")
        if prec:
            f = f.replace("0", "")  # C ignores '0' when a precision is given; Python does not
        py = f"%{f}{width}{prec}{conv}"
        cases.append((kind, py.replace(conv, "ll" + conv), (value, py)))
    got = run_cases(harness, [(k, f, v[0]) for k, f, v in cases])
    for (_, f, (v, py)), g in zip(cases, got, strict=True):
        if py[-1] == "u":
            py = py[:-1] + "d"  # Python has no %u; same digits for non-negative values
        assert g == py % v, (f, v)
    strings = [("s", "%s", "turbot"), ("s", "%-10s|", "m4"), ("s", "%8.3s|", "cortex")]
    assert run_cases(harness, strings) == ["turbot", "m4        |", "     cor|"]
