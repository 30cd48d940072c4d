"""Instantaneous kinematics of the MBCR (Eq. 5.5-5.8).

``jacobian(psi)`` is ``J_x psi~`` of Eq. 5.5/5.6: the twist ``[v; omega]`` of the origin of
the end disk of segment 3, in {G0}, per unit rate of ``psi~``.  It is assembled from the
segment Jacobians of Eq. 5.7 (``l_j`` read as ``l_i``) mapped by the adjoint of Eq. 5.8 as
corrected in the package docstring (the upper-right block is ``(g_i - g_3)^ R_{i-1}``), plus
``$_ins = [0, 0, 1, 0, 0, 0]``.
"""

from __future__ import annotations

import numpy as np

from . import _core
from .forward import PsiLike, as_psi_list
from .geometry import DEFAULT_GEOMETRY, RobotGeometry


def segment_jacobian(theta: float, delta: float, length_mm: float) -> np.ndarray:
    """Eq. 5.7: the (6, 2) Jacobian of one segment in the frame of its base disk."""
    _g, _r, jt, jd = _core.segment_local(float(theta), float(delta), float(length_mm))
    return np.array((jt, jd)).T


def jacobian(psi: PsiLike, *, geometry: RobotGeometry = DEFAULT_GEOMETRY) -> np.ndarray:
    """Eq. 5.6: the (6, 7) Jacobian ``[v; omega]`` of the end-disk origin, in {G0}."""
    values = as_psi_list(psi)
    cols = _core.jacobian_columns(_core.chain(values, geometry.lengths_mm))
    return np.array(cols).T


def pose_and_jacobian(
    psi: PsiLike, *, geometry: RobotGeometry = DEFAULT_GEOMETRY
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(p, R, J)`` from one evaluation of the chain (what a control step needs)."""
    values = as_psi_list(psi)
    ch = _core.chain(values, geometry.lengths_mm)
    cols = _core.jacobian_columns(ch)
    points, rotations, _ = ch
    return np.array(points[3]), np.array(rotations[3]).reshape(3, 3), np.array(cols).T


def point_jacobian(
    psi: PsiLike,
    segment: int,
    fraction: float,
    *,
    geometry: RobotGeometry = DEFAULT_GEOMETRY,
) -> tuple[np.ndarray, np.ndarray]:
    """Position (3,) and translational Jacobian (3, 7) of a point on the backbone.

    ``segment`` is 1, 2 or 3 and ``fraction`` in [0, 1] the arc fraction along it (the
    points subject to potential of chapter 7, Eq. 7.3).
    """
    if segment not in (1, 2, 3):
        raise ValueError(f"segment must be 1, 2 or 3, got {segment}")
    if not 0.0 <= fraction <= 1.0:
        raise ValueError(f"fraction must be in [0, 1], got {fraction}")
    values = as_psi_list(psi)
    ch = _core.chain(values, geometry.lengths_mm)
    p, cols = _core.point_translational_columns(
        values, geometry.lengths_mm, ch, segment - 1, float(fraction)
    )
    return np.array(p), np.array(cols).T
