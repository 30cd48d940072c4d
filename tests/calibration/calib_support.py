"""Shared set-up of the calibration tests: lockstep SIL units on the SIL bus,
homed through the Supervisor, out of the sheath.

Imported by each test module (it skips the module when the SIL library is not built)."""

from __future__ import annotations

import math

import numpy as np
from turbot import operations as ops
from turbot import sil
from turbot.calibration.jointmap import BACKBONE_ANGLES, HALF_PI
from turbot.calibration.tracker import SilTracker
from turbot.profile import param_by_name
from turbot.supervisor import Supervisor

from tests.sil_rig import Rig

INSERTION_MM = 5.0  # every segment out of the sheath at power-up


def homed(seed: int = 1, preop_params: dict[str, float] | None = None) -> Rig:
    """A rig homed after writing preop_params (by name) through the C ABI:
    safety parameters (timeouts, gains, ...) are refused while the drives are on."""
    # No frame log: a calibration is minutes of unit time.
    rig = Rig(seed=seed, initial_backbone_mm=[0.0] * 9 + [INSERTION_MM], log=False)
    u = rig.unit
    for name, value in (preop_params or {}).items():
        assert u.write_param(u.param_index(param_by_name(name).id), value) == 0, name
    rig.home()
    return rig


def sup_and_tracker(rig: Rig) -> tuple[Supervisor, SilTracker]:
    return rig.sup, rig.bus.tracker()


def plant_theta(segment: int, theta_rad: float, delta_rad: float, kappa_mm: float) -> float:
    """The plant's true theta with the segment's carriages placed exactly at the
    kappa map (no controller, no backlash): the plant's own elastic relation."""
    q = [0.0] * 9 + [INSERTION_MM]
    for b in range(3):
        q[3 * segment + b] = (
            kappa_mm * math.cos(delta_rad + BACKBONE_ANGLES[b]) * (theta_rad - HALF_PI)
        )
    return sil.SilUnit(initial_backbone_mm=q).true_configuration()[2 * segment]


def kappa_the_plant_needs(segment: int, theta_rad: float, delta_rad: float) -> float:
    """The kappa that makes the plant bend to theta at (theta, delta): bisection."""
    lo, hi = 1.0, 3.5
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        if plant_theta(segment, theta_rad, delta_rad, mid) > theta_rad:  # bends too little
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def read_kappa_ids(sup: Supervisor, segment: int) -> np.ndarray:
    from turbot.calibration.params_io import kappa_names

    return np.array([ops.read_param(sup, n) for n in kappa_names(segment)])
