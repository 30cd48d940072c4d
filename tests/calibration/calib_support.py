"""Shared set-up of the calibration tests: lockstep SIL units, homed, out of the sheath.

Imported by each test module (it skips the module when the SIL library is not built)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from turbot import sil
from turbot.calibration.jointmap import BACKBONE_ANGLES, HALF_PI
from turbot.calibration.port import SilPort
from turbot.calibration.tracker import SilTracker

try:
    sil.load_library()
except sil.SilLibraryMissingError as exc:  # the lead's CI builds it first
    pytest.skip(f"SIL library not built: {exc}", allow_module_level=True)

INSERTION_MM = 5.0  # every segment out of the sheath at power-up


def homed_unit(seed: int = 1) -> sil.SilUnit:
    u = sil.SilUnit(seed=seed, initial_backbone_mm=[0.0] * 9 + [INSERTION_MM])
    assert u.home(), (u.state, u.faults())
    return u


def port_and_tracker(u: sil.SilUnit) -> tuple[SilPort, SilTracker]:
    return SilPort(u), SilTracker(u)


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


def read_kappa_ids(port: SilPort, segment: int) -> np.ndarray:
    from turbot.calibration.params_io import kappa_names

    return np.array([port.read_param(n) for n in kappa_names(segment)])
