"""Trajectory.prepend_ramp: the ramp from the measured configuration.

The measurement reads a hair off what the unit holds (encoder quantisation
through Eq. 4.3); sent back as it is, a straight segment would be "a bend",
and an insertion parked on the sheath's edge would be "inside": the unit
would refuse the first group with SHEATH_INTERLOCK. Within those hairs the
ramp starts from the target; beyond them it starts from the measurement.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from turbot.trajectories import INSERTION_SNAP_MM, Trajectory

HALF_PI = math.pi / 2


def bend_at_edge() -> Trajectory:
    psi = np.array([[HALF_PI - 0.4, 0.3, HALF_PI, 0.0, HALF_PI, 0.0, 0.0]])
    return Trajectory(np.array([0.0]), psi)


def test_insertion_a_hair_inside_starts_on_the_edge():
    measured = np.array([HALF_PI - 0.4, 0.3, HALF_PI, 0.0, HALF_PI, 0.0, -0.0003])
    ramp = bend_at_edge().prepend_ramp(measured)
    assert ramp.psi[0, 6] == 0.0
    assert ramp.psi[0, :6] == pytest.approx(measured[:6], abs=0.0)


def test_insertion_beyond_the_band_starts_where_it_is():
    measured = np.array([HALF_PI, 0.0, HALF_PI, 0.0, HALF_PI, 0.0, -2 * INSERTION_SNAP_MM])
    ramp = bend_at_edge().prepend_ramp(measured)
    assert ramp.psi[0, 6] == -2 * INSERTION_SNAP_MM
    # The ramp's duration covers the insertion's move at its speed.
    assert ramp.t_s[1] >= 2 * INSERTION_SNAP_MM / 2.0


def test_measured_straight_segment_is_straight_with_the_targets_delta():
    measured = np.array([HALF_PI + 4e-4, 1.2, HALF_PI, 0.0, HALF_PI, 0.0, 0.0])
    ramp = bend_at_edge().prepend_ramp(measured)
    assert ramp.psi[0, 0] == HALF_PI and ramp.psi[0, 1] == 0.3
    bent = np.array([HALF_PI - 0.01, 1.2, HALF_PI, 0.0, HALF_PI, 0.0, 0.0])
    assert bend_at_edge().prepend_ramp(bent).psi[0, 0] == HALF_PI - 0.01
