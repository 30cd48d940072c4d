"""Forward kinematics (Eq. 5.1-5.4) at hand-computed configurations."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.linalg import expm
from turbot.kinematics import RobotGeometry, _core, backbone_points, forward, segment_frames

HP = math.pi / 2
L1, L2, L3 = 18.0, 20.0, 15.0


def hat(w):
    return np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])


@pytest.mark.parametrize("q_ins", [0.0, 7.5, -30.0])
def test_straight_robot_tip_on_axis(q_ins):
    p, R = forward([HP, 0.3, HP, -1.0, HP, 2.0, q_ins])
    assert np.allclose(p, [0.0, 0.0, L1 + L2 + L3 + q_ins], atol=1e-12)
    assert np.allclose(R, np.eye(3), atol=1e-12)


def test_segment1_bent_90deg_in_xz_plane():
    # theta1 = 0 (90 deg bend), delta1 = 0: Eq. 5.1 bends toward +x.  The arc of radius
    # l/(pi/2) ends at (l 2/pi, 0, l 2/pi) tangent to +x; segments 2, 3 continue along +x.
    p, R = forward([0.0, 0.0, HP, 0.0, HP, 0.0, 0.0])
    rho = L1 * 2 / math.pi
    assert np.allclose(p, [rho + L2 + L3, 0.0, rho], atol=1e-12)
    assert np.allclose(R[:, 2], [1.0, 0.0, 0.0], atol=1e-12)
    pts, _ = segment_frames([0.0, 0.0, HP, 0.0, HP, 0.0, 0.0])
    assert np.allclose(pts[1], [rho, 0.0, rho], atol=1e-12)


def test_bending_plane_delta_rotates_about_z():
    # delta = pi/2 bends toward -y (Eq. 5.1: [c_d, -s_d] direction); theta = pi bends the
    # other way in the plane.
    rho = L3 * 2 / math.pi
    p, R = forward([HP, 0.0, HP, 0.0, 0.0, HP, 0.0])
    assert np.allclose(p, [0.0, -rho, L1 + L2 + rho], atol=1e-12)
    assert np.allclose(R[:, 2], [0.0, -1.0, 0.0], atol=1e-12)
    p, _ = forward([HP, 0.0, math.pi, 0.0, HP, 0.0, 0.0])
    rho2 = L2 * 2 / math.pi
    assert np.allclose(p, [-(rho2 + L3), 0.0, L1 + rho2], atol=1e-12)


def test_two_segments_bent_make_a_u_turn():
    # Segments 1 and 2 each bent 90 deg (delta = 0 in their own base frames): segment 1
    # ends at (r1, 0, r1) heading +x; segment 2 turns toward its local +x, i.e. world -z,
    # ending at (r1 + r2, 0, r1 - r2); segment 3 continues along -z.
    p, R = forward([0.0, 0.0, 0.0, 0.0, HP, 0.0, 0.0])
    r1, r2 = L1 * 2 / math.pi, L2 * 2 / math.pi
    assert np.allclose(R[:, 2], [0.0, 0.0, -1.0], atol=1e-12)
    assert np.allclose(p, [r1 + r2, 0.0, r1 - r2 - L3], atol=1e-12)


def test_closed_form_rotation_equals_eq_5_2_product_of_exponentials():
    rng = np.random.default_rng(1)
    e2, e3 = np.array([0, 1.0, 0]), np.array([0, 0, 1.0])
    for _ in range(20):
        th, de = rng.uniform(0, math.pi), rng.uniform(-math.pi, math.pi)
        _g, r9, _jt, _jd = _core.segment_local(th, de, 10.0)
        ref = expm(hat(e3) * -de) @ expm(hat(e2) * (HP - th)) @ expm(hat(e3) * de)
        assert np.allclose(np.array(r9).reshape(3, 3), ref, atol=1e-13)


def test_eq_5_1_position_matches_printed_formula_away_from_straight():
    rng = np.random.default_rng(2)
    for _ in range(20):
        th, de, length = rng.uniform(0, 1.4), rng.uniform(-3, 3), rng.uniform(5, 30)
        g, _r, _jt, _jd = _core.segment_local(th, de, length)
        u = th - HP
        s_t, c_t, c_d, s_d = math.sin(th), math.cos(th), math.cos(de), math.sin(de)
        ref = length / u * np.array([c_d * (s_t - 1), -s_d * (s_t - 1), -c_t])  # Eq. 5.1
        assert np.allclose(g, ref, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("phi", [0.0, 1e-12, 1e-9, 1e-4, 0.049999, 0.05, 0.050001, -0.05, 0.3])
def test_shape_functions_continuous_through_series_threshold(phi):
    # Below 1e-3 the direct formulas themselves lose digits to cancellation, so the
    # reference there is the 3-term Taylor series; above, the exact formulas.
    a, b, da, db = _core.shape_functions(phi)
    if abs(phi) < 1e-3:
        p2 = phi * phi
        assert a == pytest.approx(phi / 2 - phi * p2 / 24, abs=1e-16)
        assert b == pytest.approx(1.0 - p2 / 6 + p2 * p2 / 120, abs=1e-16)
        assert da == pytest.approx(0.5 - p2 / 8 + p2 * p2 / 144, abs=1e-16)
        assert db == pytest.approx(-phi / 3 + phi * p2 / 30, abs=1e-16)
        return
    s, c = math.sin(phi), math.cos(phi)
    assert a == pytest.approx((1 - c) / phi, rel=1e-10)
    assert b == pytest.approx(s / phi, rel=1e-14)
    assert da == pytest.approx((phi * s - (1 - c)) / phi**2, rel=1e-9)
    assert db == pytest.approx((phi * c - s) / phi**2, rel=1e-8)


def test_near_straight_is_smooth():
    base = [HP, 0.7, HP, -0.4, HP, 2.0, 0.0]
    p0, _ = forward(base)
    for eps in (1e-15, 1e-9, 1e-6):
        psi = list(base)
        psi[0] = HP - eps
        p, _ = forward(psi)
        # A bend eps moves the tip by ~ eps * (l1/2 + l2 + l3) laterally.
        assert np.linalg.norm(p - p0) <= eps * (L1 / 2 + L2 + L3) * 1.01 + 1e-12


def test_rotation_is_orthonormal():
    rng = np.random.default_rng(3)
    for _ in range(20):
        psi = np.r_[rng.uniform(0, math.pi, 6), rng.uniform(-10, 10)]
        psi[1::2] = rng.uniform(-math.pi, math.pi, 3)
        _p, R = forward(psi)
        assert np.allclose(R @ R.T, np.eye(3), atol=1e-13)
        assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-13)


def test_geometry_is_configurable():
    g = RobotGeometry(lengths_mm=(26, 20, 19), pitch_radius_mm=2.0)
    p, _ = forward([HP, 0, HP, 0, HP, 0, 1.0], geometry=g)
    assert p[2] == pytest.approx(66.0)
    with pytest.raises(ValueError):
        RobotGeometry(lengths_mm=(1.0, -2.0, 3.0))
    with pytest.raises(ValueError):
        RobotGeometry(lengths_mm=(1.0, 2.0))
    with pytest.raises(ValueError):
        RobotGeometry(pitch_radius_mm=0.0)


def test_bad_configuration_rejected():
    with pytest.raises(ValueError, match="7 entries"):
        forward([HP] * 6)
    with pytest.raises(ValueError, match="finite"):
        forward([HP, 0, HP, 0, math.nan, 0, 0])


def test_backbone_points_follow_the_arc():
    psi = [0.0, 0.0, HP, 0.0, HP, 0.0, 2.0]
    pts = backbone_points(psi, samples_per_segment=8)
    assert pts.shape == (25, 3)
    assert np.allclose(pts[0], [0, 0, 2.0])
    assert np.allclose(pts[-1], forward(psi)[0])
    rho = L1 * 2 / math.pi  # segment 1 lies on a circle of radius rho centred at (rho, 0, 2)
    d = np.linalg.norm(pts[:9] - [rho, 0.0, 2.0], axis=1)
    assert np.allclose(d, rho, atol=1e-12)
