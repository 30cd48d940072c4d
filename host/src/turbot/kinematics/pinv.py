"""Regularised pseudo-inverses of the seed (Eq. 4.4, Eq. 5.27 / 7.15).

Both are computed with ``numpy.linalg.solve`` on the small symmetric system instead of an
explicit inverse (cheaper and better conditioned).
"""

from __future__ import annotations

import numpy as np


def regularized_pinv(J: np.ndarray, eps: float) -> np.ndarray:
    """Eq. 4.4: ``J^+ = (J^T J + eps I_n)^-1 J^T`` for ``J`` of shape (m, n).

    ``eps > 0`` regularises singular configurations (straight segments, where the
    bending-plane columns vanish); ``eps = 0`` is the plain left pseudo-inverse of a full
    column-rank ``J``.
    """
    J = np.asarray(J, dtype=float)
    if J.ndim != 2:
        raise ValueError(f"J must be 2-D, got shape {J.shape}")
    if eps < 0.0:
        raise ValueError(f"eps must be >= 0, got {eps}")
    n = J.shape[1]
    return np.linalg.solve(J.T @ J + eps * np.eye(n), J.T)


def _inverse_weights(n: int, weights: np.ndarray | None) -> np.ndarray:
    if weights is None:
        return np.ones(n)
    w = np.asarray(weights, dtype=float)
    if w.shape != (n,):
        raise ValueError(f"weights must be the diagonal of W, shape ({n},), got {w.shape}")
    if not np.all(w > 0.0):
        raise ValueError("weights must be positive (W positive definite)")
    return 1.0 / w


def weighted_pinv(J: np.ndarray, weights: np.ndarray | None = None, eps: float = 0.0) -> np.ndarray:
    """Eq. 5.27 (and Eq. 7.15): ``J^+ = W^-1 J^T (J W^-1 J^T + eps I_m)^-1``.

    ``weights`` is the diagonal of the positive-definite ``W`` (None: identity).  For
    ``eps -> 0`` and full row rank, ``J^+ xi`` is the solution of ``J x = xi`` with the least
    weighted norm ``x^T W x``.
    """
    J = np.asarray(J, dtype=float)
    if J.ndim != 2:
        raise ValueError(f"J must be 2-D, got shape {J.shape}")
    if eps < 0.0:
        raise ValueError(f"eps must be >= 0, got {eps}")
    m, n = J.shape
    winv = _inverse_weights(n, weights)
    jw = J * winv  # J W^-1 (W diagonal)
    # (A^-1 J W^-1)^T with A = J W^-1 J^T + eps I symmetric.
    return np.linalg.solve(jw @ J.T + eps * np.eye(m), jw).T


def weighted_pinv_apply(
    J: np.ndarray, xi: np.ndarray, weights: np.ndarray | None = None, eps: float = 0.0
) -> np.ndarray:
    """``weighted_pinv(J, weights, eps) @ xi`` without forming the pseudo-inverse."""
    J = np.asarray(J, dtype=float)
    m, n = J.shape
    winv = _inverse_weights(n, weights)
    jw = J * winv
    y = np.linalg.solve(jw @ J.T + eps * np.eye(m), np.asarray(xi, dtype=float))
    return jw.T @ y
