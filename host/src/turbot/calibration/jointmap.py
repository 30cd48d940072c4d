"""The unit's configuration -> joint map (Eq. 5.10 without lambda) and its pre-warp.

Algorithm 2 iterates a trial gain kappa at one knot. Writing every trial into
the unit would change its parameters before the calibration has succeeded (and
the unit refuses kappa writes while ENABLED, so every iteration would cost a
STOP/START). Instead the host keeps the unit's grids as they are and *pre-warps*
the commanded bend: it sends theta' such that the unit's own map produces the
joints the trial kappa would,

    kappa_unit(theta', delta) (theta' - pi/2) = kappa_trial (theta - pi/2),

which is exact for the three joints of the segment because both sides share
cos(delta + (j-1) 2 pi / 3). The unit's parameters change only once, at the
end, when the whole grid has converged.
"""

from __future__ import annotations

import math

import numpy as np

from turbot.calibration.grid import KappaGrid
from turbot.profile import profile

HALF_PI = 0.5 * math.pi
BACKBONE_ANGLES = np.array([0.0, 2.0 * math.pi / 3.0, 4.0 * math.pi / 3.0])


def pitch_radius_mm() -> float:
    return float(profile()["geometry"]["pitch_radius_mm"])


def segment_joints(kappa_mm: float, theta_rad: float, delta_rad: float) -> np.ndarray:
    """q_ij = kappa cos(delta + (j-1) 2pi/3) (theta - pi/2), j = 1..3."""
    return kappa_mm * np.cos(delta_rad + BACKBONE_ANGLES) * (theta_rad - HALF_PI)


def unit_joints(grids: list[KappaGrid], psi: np.ndarray) -> np.ndarray:
    """The ten joint targets the unit computes for psi (7,) with its grids."""
    q = np.zeros(10)
    for s in range(3):
        th, de = float(psi[2 * s]), float(psi[2 * s + 1])
        q[3 * s : 3 * s + 3] = segment_joints(grids[s](th, de), th, de)
    q[6:9] += q[3:6]  # segment 3's backbones run through segment 2 (Eq. 4.1)
    q[9] = psi[6]
    return q


def unit_joints_many(grids: list[KappaGrid], psi: np.ndarray) -> np.ndarray:
    """unit_joints for an (M, 7) array of configurations -> (M, 10)."""
    psi = np.atleast_2d(psi)
    q = np.zeros((psi.shape[0], 10))
    for s in range(3):
        th, de = psi[:, 2 * s], psi[:, 2 * s + 1]
        k = grids[s].evaluate(th, de)
        q[:, 3 * s : 3 * s + 3] = (k * (th - HALF_PI))[:, None] * np.cos(
            de[:, None] + BACKBONE_ANGLES[None, :]
        )
    q[:, 6:9] += q[:, 3:6]
    q[:, 9] = psi[:, 6]
    return q


def prewarp_theta(grid: KappaGrid, theta_rad: float, delta_rad: float, kappa_mm: float) -> float:
    """theta' whose unit map equals kappa_mm at (theta, delta); see the module doc.

    Solved by bisection on the bend phi' = pi/2 - theta' in [0, pi/2]: the
    unit's bend kappa_u(theta') phi' is increasing in phi' for any grid with
    kappa > 0 that does not fall faster than 1/phi (a gain cannot halve
    between 5 deg knots); ValueError when no theta' in [0, pi/2] reaches it.
    """
    phi = HALF_PI - theta_rad
    want = kappa_mm * phi
    if abs(want) < 1e-15:
        return HALF_PI

    def bend(phi_p: float) -> float:
        return grid(HALF_PI - phi_p, delta_rad) * phi_p

    lo, hi = 0.0, HALF_PI
    if bend(hi) < want:
        raise ValueError(
            f"kappa {kappa_mm:.4f} mm at theta {math.degrees(theta_rad):.2f} deg needs a "
            "commanded bend beyond 90 deg"
        )
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        if bend(mid) < want:
            lo = mid
        else:
            hi = mid
    return HALF_PI - 0.5 * (lo + hi)
