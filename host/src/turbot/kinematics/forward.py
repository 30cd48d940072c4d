"""Forward kinematics of the 3-segment MBCR (Eq. 5.1-5.4).

``forward(psi)`` returns the position and rotation of the end disk of segment 3 (the
end-effector frame {G4} of the seed, with no tool offset) in {G0}, the frame at the distal
face of the resectoscope sheath.  The base rotation of Eq. 5.3 is the identity and q_ins
translates the base disk along z of {G0}.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from . import _core
from .geometry import DEFAULT_GEOMETRY, N_CONFIG, RobotGeometry

PsiLike = Sequence[float] | np.ndarray


def as_psi_list(psi: PsiLike) -> list[float]:
    """Validate a configuration vector and return it as a list of 7 Python floats."""
    values = psi.tolist() if isinstance(psi, np.ndarray) else [float(x) for x in psi]
    if len(values) != N_CONFIG:
        raise ValueError(f"psi must have {N_CONFIG} entries, got {len(values)}")
    if not all(math.isfinite(x) for x in values):
        raise ValueError(f"psi must be finite, got {values}")
    return values


def forward(
    psi: PsiLike, *, geometry: RobotGeometry = DEFAULT_GEOMETRY
) -> tuple[np.ndarray, np.ndarray]:
    """End-disk pose ``(p (3,), R (3,3))`` in {G0} (Eq. 5.1-5.4).

    The straight robot ``theta_i = pi/2`` gives ``p = (0, 0, l1 + l2 + l3 + q_ins)`` and
    ``R = I``; near straight, Eq. 5.1 is evaluated by its series (no division by zero).
    """
    values = as_psi_list(psi)
    points, rotations, _ = _core.chain(values, geometry.lengths_mm)
    return np.array(points[3]), np.array(rotations[3]).reshape(3, 3)


def segment_frames(
    psi: PsiLike, *, geometry: RobotGeometry = DEFAULT_GEOMETRY
) -> tuple[np.ndarray, np.ndarray]:
    """Origins ``(4, 3)`` and rotations ``(4, 3, 3)`` of the base disk and the 3 end disks."""
    values = as_psi_list(psi)
    points, rotations, _ = _core.chain(values, geometry.lengths_mm)
    return np.array(points), np.array(rotations).reshape(4, 3, 3)


def backbone_points(
    psi: PsiLike,
    *,
    geometry: RobotGeometry = DEFAULT_GEOMETRY,
    samples_per_segment: int = 10,
) -> np.ndarray:
    """Points along the central backbone, base to tip, ``(3 * samples_per_segment + 1, 3)``.

    Each segment is sampled at arc fractions ``k / samples_per_segment`` (constant
    curvature), used for drawing and for the visual occlusion index (Eq. 7.19).
    """
    if samples_per_segment < 1:
        raise ValueError("samples_per_segment must be >= 1")
    values = as_psi_list(psi)
    ch = _core.chain(values, geometry.lengths_mm)
    points, rotations, _ = ch
    out = [points[0]]
    for seg in range(3):
        base = points[seg]
        rot = rotations[seg]
        for k in range(1, samples_per_segment + 1):
            frac = k / samples_per_segment
            g, _jt, _jd = _core.partial_segment_local(
                values[2 * seg], values[2 * seg + 1], geometry.lengths_mm[seg], frac
            )
            d = _core.mat_vec(rot, g[0], g[1], g[2])
            out.append((base[0] + d[0], base[1] + d[1], base[2] + d[2]))
    return np.array(out)
