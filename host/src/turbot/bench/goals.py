"""Goals of the benchmark figures, as the issues state them."""

from __future__ import annotations

import operator
from collections.abc import Callable
from dataclasses import dataclass


@dataclass(frozen=True)
class Goal:
    text: str
    ok: Callable[[float], bool]


def _le(x: float) -> Goal:
    return Goal(f"<= {x:g}", lambda v: operator.le(v, x))


def _eq(x: float) -> Goal:
    return Goal(f"== {x:g}", lambda v: v == x)


GOALS: dict[str, Goal] = {
    "tracking.steady_state_error_um_max": _le(1.3),
    "homing.repeatability_um_sigma_max": _le(2.0),
    "homing.time_s_all_joints": _le(3.0),
    "latency.roundtrip_ms_p50_sim": _le(2.0),
    "latency.roundtrip_ms_p50_vcan": _le(2.0),
    "loop.jitter_us_p99": _le(100.0),
    "loop.missed_deadlines": _eq(0),
    "kin.step_us_median": _le(100.0),
    "params.powercut_losses": _eq(0),
    "m4.tick_us_at_170mhz_estimate": _le(100.0),
    "m4.ram_bytes": _le(32 * 1024),
    "bus.load_percent_predicted": _le(50.0),
    # Issue 9: after calibration, mean bending error over pi/6..pi/2 x all delta.
    "calib.bending_error_deg_mean_after_seg1": _le(0.5),
    "calib.bending_error_deg_mean_after_seg2": _le(0.5),
    "calib.bending_error_deg_mean_after_seg3": _le(0.5),
}


def verdict(key: str, value: float) -> str:
    goal = GOALS.get(key)
    if goal is None:
        return ""
    return "met" if goal.ok(value) else "MISSED"
