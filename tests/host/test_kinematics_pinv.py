"""Pseudo-inverses of Eq. 4.4 and Eq. 5.27."""

from __future__ import annotations

import numpy as np
import pytest
from turbot.kinematics import regularized_pinv, weighted_pinv, weighted_pinv_apply


def test_regularized_pinv_eps0_is_moore_penrose_for_full_column_rank():
    rng = np.random.default_rng(30)
    J = rng.normal(size=(9, 6))
    P = regularized_pinv(J, 0.0)
    assert np.allclose(P, np.linalg.pinv(J), atol=1e-12)
    assert np.allclose(J @ P @ J, J, atol=1e-12)
    assert np.allclose(P @ J @ P, P, atol=1e-12)
    assert np.allclose((J @ P).T, J @ P, atol=1e-12)
    assert np.allclose(P @ J, np.eye(6), atol=1e-12)


def test_regularized_pinv_damps_small_singular_values():
    # sigma -> sigma / (sigma^2 + eps): a singular direction gives 0 instead of infinity.
    U, _, Vt = np.linalg.svd(np.random.default_rng(31).normal(size=(4, 3)), full_matrices=False)
    sig = np.array([2.0, 0.1, 0.0])
    J = U @ np.diag(sig) @ Vt
    eps = 1e-2
    P = regularized_pinv(J, eps)
    expected = Vt.T @ np.diag(sig / (sig**2 + eps)) @ U.T
    assert np.allclose(P, expected, atol=1e-12)
    assert np.all(np.isfinite(P))


def test_weighted_pinv_identity_weights_is_moore_penrose_for_full_row_rank():
    J = np.random.default_rng(32).normal(size=(5, 7))
    P = weighted_pinv(J, None, 0.0)
    assert np.allclose(P, np.linalg.pinv(J), atol=1e-12)
    assert np.allclose(J @ P, np.eye(5), atol=1e-12)


def test_weighted_pinv_gives_least_weighted_norm_solution():
    rng = np.random.default_rng(33)
    J = rng.normal(size=(5, 7))
    xi = rng.normal(size=5)
    w = rng.uniform(0.5, 20.0, 7)
    x = weighted_pinv(J, w, 0.0) @ xi
    assert np.allclose(J @ x, xi, atol=1e-12)
    null = np.linalg.svd(J)[2][5:].T  # basis of the null space
    cost = x @ (w * x)
    for _ in range(50):
        y = x + null @ rng.normal(size=2)
        assert y @ (w * y) >= cost - 1e-12
    # A heavily weighted variable barely moves.
    w2 = np.ones(7)
    w2[3] = 1e6
    assert abs((weighted_pinv(J, w2, 0.0) @ xi)[3]) < 1e-4 * np.abs(weighted_pinv(J) @ xi).max()


def test_weighted_pinv_apply_equals_matrix_form():
    rng = np.random.default_rng(34)
    J, xi, w = rng.normal(size=(5, 7)), rng.normal(size=5), rng.uniform(1, 3, 7)
    assert np.allclose(weighted_pinv_apply(J, xi, w, 1e-4), weighted_pinv(J, w, 1e-4) @ xi)


def test_eq_5_27_regularisation_bounds_rates_at_a_singularity():
    J = np.array([[1.0, 0.0, 0.0], [0.0, 1e-9, 0.0]])
    x = weighted_pinv(J, None, 1e-4) @ np.array([0.0, 1.0])
    assert np.abs(x).max() < 1e-4  # undamped this would be 1e9


def test_argument_checks():
    with pytest.raises(ValueError):
        regularized_pinv(np.zeros(3), 0.0)
    with pytest.raises(ValueError):
        regularized_pinv(np.eye(3), -1.0)
    with pytest.raises(ValueError):
        weighted_pinv(np.eye(3), np.array([1.0, 0.0, 1.0]))
    with pytest.raises(ValueError):
        weighted_pinv(np.eye(3), np.ones(2))
