"""Configuration <-> joint map of the actuation unit (Eq. 4.1, 4.3, 4.4, 5.9, 5.10).

``q_ij = r cos(delta_i + (j-1) 2pi/3) (theta_i - pi/2)`` for segments 1 and 2, and
``q_3j = q_2j + r cos(delta_3 + (j-1) 2pi/3) (theta_3 - pi/2)``: the actuators of segment 3
move with those of segment 2 (Eq. 4.1 third line, Eq. 5.10).  This is Eq. 5.10 with
``kappa_i = r`` and no backlash term; the firmware applies its own compensation.  The 10th
joint is the insertion stage, ``q_ins`` itself.

The inverse (configuration from measured joints) is the least-squares solution of Eq. 4.3
with the regularised pseudo-inverse of Eq. 4.4, started from the closed-form solution
described in :func:`configuration_from_joints`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from .forward import PsiLike, as_psi_list
from .geometry import DEFAULT_GEOMETRY, HALF_PI, N_JOINTS, RobotGeometry
from .pinv import regularized_pinv

TWO_PI_3 = 2.0 * math.pi / 3.0
_KAPPA = (0.0, TWO_PI_3, 2.0 * TWO_PI_3)  # (j-1) 2pi/3


def joint_positions_list(psi: list[float], r: float) -> list[float]:
    """Eq. 4.1 on plain floats (the fast path used by the control loop)."""
    out: list[float] = []
    for i in range(3):
        u = psi[2 * i] - HALF_PI
        d = psi[2 * i + 1]
        own = [r * math.cos(d + k) * u for k in _KAPPA]
        if i == 2:
            own = [out[3 + j] + own[j] for j in range(3)]  # q_3j = q_2j + ...
        out.extend(own)
    out.append(psi[6])
    return out


def joint_positions(psi: PsiLike, *, geometry: RobotGeometry = DEFAULT_GEOMETRY) -> np.ndarray:
    """Actuator positions (10,) in mm, segment-major, then q_ins (Eq. 4.1 / 5.10)."""
    return np.array(joint_positions_list(as_psi_list(psi), geometry.pitch_radius_mm))


def joint_jacobian(psi: PsiLike, *, geometry: RobotGeometry = DEFAULT_GEOMETRY) -> np.ndarray:
    """``J_q psi~`` (10, 7): derivative of :func:`joint_positions` (Eq. 4.2, with q_ins).

    ``dq_ij/dtheta_i = r cos(delta_ij)``, ``dq_ij/ddelta_i = -r sin(delta_ij)(theta_i - pi/2)``;
    the rows of segment 3 also carry segment 2's columns (actuator coupling).
    """
    values = as_psi_list(psi)
    r = geometry.pitch_radius_mm
    J = np.zeros((N_JOINTS, 7))
    for i in range(3):
        u = values[2 * i] - HALF_PI
        d = values[2 * i + 1]
        for j, k in enumerate(_KAPPA):
            J[3 * i + j, 2 * i] = r * math.cos(d + k)
            J[3 * i + j, 2 * i + 1] = -r * math.sin(d + k) * u
    J[6:9, 2:4] = J[3:6, 2:4]
    J[9, 6] = 1.0
    return J


def _branch_distance(u: float, d: float, rho: float, theta_ref: float, delta_ref: float) -> float:
    """Distance of the branch (u, d) from the reference in (theta, delta), delta mod 2 pi."""
    wrap = math.remainder(d - delta_ref, 2.0 * math.pi)
    return (HALF_PI + u - theta_ref) ** 2 + (rho * wrap) ** 2


def _closed_form(q: np.ndarray, r: float, psi0: list[float] | None) -> list[float]:
    """Exact least-squares configuration from joints (linear in a = u cos d, b = u sin d).

    With ``u = theta - pi/2``, ``q_ij = r (a cos k_j - b sin k_j)`` is linear in ``(a, b)``
    and ``M^T M = 1.5 I`` for ``M = [cos k_j, -sin k_j]``; segment 3 uses ``q_3 - q_2``.
    ``(a, b) -> (u, delta)`` is polar with two branches (u, d) and (-u, d + pi): we take the
    one nearest ``psi0`` or, without ``psi0``, ``theta <= pi/2`` (u <= 0).  A straight
    segment (u = 0) keeps ``psi0``'s delta (0 without psi0): delta is unobservable there.
    """
    psi: list[float] = []
    segs = (q[0:3], q[3:6], q[6:9] - q[3:6])
    for i, qi in enumerate(segs):
        a = sum(qi[j] * math.cos(k) for j, k in enumerate(_KAPPA)) / (1.5 * r)
        b = -sum(qi[j] * math.sin(k) for j, k in enumerate(_KAPPA)) / (1.5 * r)
        rho = math.hypot(a, b)
        if psi0 is None:
            theta_ref, delta_ref = 0.0, 0.0
        else:
            theta_ref, delta_ref = psi0[2 * i], psi0[2 * i + 1]
        if rho == 0.0:
            psi.extend((HALF_PI, delta_ref))
            continue
        d_pos = math.atan2(b, a)  # branch u = +rho (theta > pi/2)
        d_neg = math.atan2(-b, -a)  # branch u = -rho (theta < pi/2)
        if psi0 is None:
            u, d = -rho, d_neg
        else:
            near_neg = _branch_distance(-rho, d_neg, rho, theta_ref, delta_ref)
            near_pos = _branch_distance(rho, d_pos, rho, theta_ref, delta_ref)
            u, d = (-rho, d_neg) if near_neg <= near_pos else (rho, d_pos)
        # Unwrap delta next to the reference so that a measured trajectory stays continuous.
        d = delta_ref + math.remainder(d - delta_ref, 2.0 * math.pi)
        psi.extend((HALF_PI + u, d))
    psi.append(float(q[9]))
    return psi


def configuration_from_joints(
    q_mm: Sequence[float] | np.ndarray,
    psi0: PsiLike | None = None,
    *,
    geometry: RobotGeometry = DEFAULT_GEOMETRY,
    eps: float = 1e-7,
    max_iter: int = 20,
    tol: float = 1e-13,
) -> np.ndarray:
    """Least-squares configuration (7,) from measured joints (10,) (Eq. 4.3 with Eq. 4.4).

    Starts from the closed-form least-squares solution (branch nearest ``psi0``) and
    refines with Gauss-Newton steps ``psi += J_q^+ (q - q(psi))`` using the regularised
    pseudo-inverse of Eq. 4.4 (default ``eps = 1e-7``, the seed's value), until the step
    norm is below ``tol``.  Inconsistent measurements (e.g. backbones of one segment that
    disagree) give the least-squares fit.
    """
    q = np.asarray(q_mm, dtype=float)
    if q.shape != (N_JOINTS,):
        raise ValueError(f"q_mm must have shape ({N_JOINTS},), got {q.shape}")
    if not np.all(np.isfinite(q)):
        raise ValueError("q_mm must be finite")
    ref = None if psi0 is None else as_psi_list(psi0)
    psi = np.array(_closed_form(q, geometry.pitch_radius_mm, ref))
    for _ in range(max_iter):
        residual = q - joint_positions(psi, geometry=geometry)
        step = regularized_pinv(joint_jacobian(psi, geometry=geometry), eps) @ residual
        psi = psi + step
        if float(np.linalg.norm(step)) < tol:
            break
    return psi
