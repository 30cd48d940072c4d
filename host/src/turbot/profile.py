"""The actuation profile and the parameter table, read from protocol/.

The same two TOML files become the firmware's generated headers, so the host
never holds a copy of a limit, a length or a parameter id.
"""

from __future__ import annotations

import math
import re
import tomllib
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

from turbot._paths import protocol_dir

JOINT_COUNT = 10
INSERTION_JOINT = 9
GROUP_OF_JOINT = ("seg1",) * 3 + ("seg2",) * 3 + ("seg3",) * 3 + ("insertion",)
JOINT_NAMES = ("q11", "q12", "q13", "q21", "q22", "q23", "q31", "q32", "q33", "q_ins")


@lru_cache(maxsize=1)
def profile() -> dict[str, Any]:
    return tomllib.loads((protocol_dir() / "turbot_profile.toml").read_text())


@lru_cache(maxsize=1)
def parameter_table() -> dict[str, Any]:
    return tomllib.loads((protocol_dir() / "parameters.toml").read_text())


def joint_profile(joint: int) -> dict[str, Any]:
    if not 0 <= joint < JOINT_COUNT:
        raise ValueError(f"joint {joint} outside 0..{JOINT_COUNT - 1}")
    return profile()["joint"][GROUP_OF_JOINT[joint]]


def segment_lengths_mm() -> tuple[float, float, float]:
    a, b, c = profile()["geometry"]["segment_lengths_mm"]
    return float(a), float(b), float(c)


def joint_limits_mm(joint: int) -> tuple[float, float]:
    """Soft limits: the stroke centred on straight, less the soft-limit margin."""
    jp = joint_profile(joint)
    half = jp["stroke_mm"] / 2 - jp["soft_limit_margin_mm"]
    return -half, half


def lookup(profile_dict: dict[str, Any], key: str) -> Any:
    """A dotted key of the profile, e.g. 'joint.seg1.max_speed_mm_s'."""
    node: Any = profile_dict
    for part in key.split("."):
        if not isinstance(node, dict) or part not in node:
            raise KeyError(f"profile has no key {key!r}")
        node = node[part]
    return node


def _resolve(profile_dict: dict[str, Any], value: Any, group: str | None) -> float:
    if isinstance(value, str):
        value = lookup(profile_dict, value.replace("{group}", group or ""))
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f"parameter bound/default {value!r} is not a number")
    return float(value)


@dataclass(frozen=True)
class Param:
    """One runtime parameter: its name as the CLI writes it, e.g. pid_kp[3]."""

    name: str
    id: int
    minimum: float
    maximum: float
    default: float
    unit: str
    doc: str

    @property
    def family(self) -> str:
        return self.name.split("[")[0]

    def check(self, value: float) -> None:
        if not math.isfinite(value):
            raise ValueError(f"{self.name}: {value} is not a finite number")
        if not self.minimum <= value <= self.maximum:
            raise ValueError(
                f"{self.name} = {value:g} outside [{self.minimum:g}, {self.maximum:g}] {self.unit}"
            )


def build_parameters(profile_dict: dict[str, Any], table: dict[str, Any]) -> tuple[Param, ...]:
    """Expand protocol/parameters.toml into one Param per wire id, in id order.

    The firmware's generator (firmware/tools/gen_config.py) uses this same
    function, so the host and the unit agree on every id, bound and default.
    """
    kappa = profile_dict["kappa"]
    knots = int(kappa["theta_knots"]) * int(kappa["delta_knots"])

    def make(p: dict[str, Any], name: str, pid: int, group: str | None) -> Param:
        return Param(
            name,
            pid,
            _resolve(profile_dict, p["min"], group),
            _resolve(profile_dict, p["max"], group),
            _resolve(profile_dict, p["default"], group),
            p.get("unit", ""),
            p.get("doc", ""),
        )

    out: list[Param] = [make(p, p["name"], int(p["id"]), None) for p in table.get("scalar", [])]
    for p in table.get("per_joint", []):
        for j, g in enumerate(GROUP_OF_JOINT):
            out.append(make(p, f"{p['name']}[{j}]", int(p["id_base"]) + j, g))
    for p in table.get("kappa_grid", []):
        for s in range(3):
            for k in range(knots):
                pid = int(p["id_base"]) + s * int(p["segment_stride"]) + k
                out.append(make(p, f"{p['name']}[{s}][{k}]", pid, None))
    ids = [p.id for p in out]
    if ids != sorted(set(ids)):
        raise ValueError("parameter ids must be unique and increase down the table")
    if ids and max(ids) > 0xFFF:
        raise ValueError("parameter id beyond the 12-bit param_id signal")
    for p in out:
        if not p.minimum <= p.default <= p.maximum:
            raise ValueError(
                f"default of {p.name} ({p.default}) outside [{p.minimum}, {p.maximum}]"
            )
    return tuple(out)


@lru_cache(maxsize=1)
def parameters() -> tuple[Param, ...]:
    return build_parameters(profile(), parameter_table())


@lru_cache(maxsize=1)
def _by_name() -> dict[str, Param]:
    return {p.name: p for p in parameters()}


@lru_cache(maxsize=1)
def _by_id() -> dict[int, Param]:
    return {p.id: p for p in parameters()}


_NAME = re.compile(r"^[a-z_0-9]+(\[\d+\]){0,2}$")


def param_by_name(name: str) -> Param:
    """Look up 'watchdog_timeout_ms', 'pid_kp[3]' or 'kappa[1][40]'."""
    if not _NAME.match(name):
        raise KeyError(f"{name!r} is not a parameter name (e.g. pid_kp[3])")
    try:
        return _by_name()[name]
    except KeyError:
        base = name.split("[")[0]
        family = [p.name for p in parameters() if p.name.split("[")[0] == base]
        if family:
            raise KeyError(
                f"no parameter {name!r}: {base} has {family[0]} .. {family[-1]}"
            ) from None
        raise KeyError(f"no parameter {name!r}") from None


def param_by_id(param_id: int) -> Param:
    try:
        return _by_id()[param_id]
    except KeyError:
        raise KeyError(f"no parameter with id 0x{param_id:03X}") from None
