"""Joint map (Eq. 4.1 / 5.10), its Jacobian and the least-squares inverse (Eq. 4.3/4.4)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from turbot.kinematics import (
    RobotGeometry,
    configuration_from_joints,
    joint_jacobian,
    joint_positions,
)

HP = math.pi / 2
R = 1.725


def test_straight_robot_has_zero_backbone_displacements():
    q = joint_positions([HP, 1.0, HP, -2.0, HP, 0.5, -12.0])
    assert np.allclose(q[:9], 0.0, atol=1e-15)
    assert q[9] == -12.0


def test_hand_values_segment1_bent_90deg_in_plane_0():
    # q_1j = r cos((j-1) 120 deg) (0 - pi/2): backbone 1 pulled by r pi/2, the others pushed
    # by half of that.
    q = joint_positions([0.0, 0.0, HP, 0.0, HP, 0.0, 0.0])
    assert q[0] == pytest.approx(-R * HP)
    assert q[1] == pytest.approx(R * HP / 2)
    assert q[2] == pytest.approx(R * HP / 2)
    assert np.allclose(q[3:9], 0.0, atol=1e-15)


def test_hand_values_bending_plane_rotates_the_load():
    # delta = 90 deg: backbone 1 (at cos 90 deg = 0) does not move; 2 and 3 at cos 210 and
    # cos 330 deg take -+ sqrt(3)/2.
    q = joint_positions([HP, 0.0, 0.5, HP, HP, 0.0, 0.0])
    u = 0.5 - HP
    assert q[3] == pytest.approx(0.0, abs=1e-15)
    assert q[4] == pytest.approx(R * math.cos(math.radians(210)) * u)
    assert q[5] == pytest.approx(R * math.cos(math.radians(330)) * u)


def test_segment3_actuators_carry_segment2_motion():
    # Segment 2 bent, segment 3 straight: segment 3's actuators copy segment 2's.
    q = joint_positions([HP, 0.0, 0.3, 0.7, HP, 0.0, 0.0])
    assert np.allclose(q[6:9], q[3:6])
    # Both bent the same way: segment 3's actuators travel twice as far.
    q = joint_positions([HP, 0.0, 0.5, 1.2, 0.5, 1.2, 0.0])
    assert np.allclose(q[6:9], 2 * q[3:6])
    # Opposite bends cancel at segment 3's actuators.
    q = joint_positions([HP, 0.0, 0.5, 1.2, math.pi - 0.5, 1.2, 0.0])
    assert np.allclose(q[6:9], 0.0, atol=1e-14)


def test_backbones_of_a_segment_sum_to_zero():
    # cos(d) + cos(d + 120) + cos(d + 240) = 0: the central backbone length is unchanged.
    rng = np.random.default_rng(20)
    for _ in range(10):
        psi = np.r_[rng.uniform(0, math.pi, 6), 0.0]
        q = joint_positions(psi)
        assert abs(q[0:3].sum()) < 1e-13 and abs(q[3:6].sum()) < 1e-13


def test_pitch_radius_scales_the_map():
    psi = [0.4, 0.3, 1.2, -1.0, 2.0, 2.2, 5.0]
    q1 = joint_positions(psi)
    q2 = joint_positions(psi, geometry=RobotGeometry(pitch_radius_mm=2 * R))
    assert np.allclose(q2[:9], 2 * q1[:9]) and q2[9] == q1[9]


def test_joint_jacobian_matches_finite_differences():
    rng = np.random.default_rng(21)
    for _ in range(10):
        psi = np.r_[rng.uniform(0, math.pi, 6), rng.uniform(-5, 5)]
        J = joint_jacobian(psi)
        h = 1e-6
        for k in range(7):
            a, b = psi.copy(), psi.copy()
            a[k] += h
            b[k] -= h
            assert np.allclose(
                J[:, k], (joint_positions(a) - joint_positions(b)) / (2 * h), atol=1e-8
            )


def test_inverse_round_trip_without_guess_takes_the_theta_below_pi_2_branch():
    rng = np.random.default_rng(22)
    for _ in range(20):
        psi = np.empty(7)
        psi[0:6:2] = rng.uniform(0.05, HP - 0.05, 3)
        psi[1:6:2] = rng.uniform(-math.pi, math.pi, 3)
        psi[6] = rng.uniform(-40, 40)
        est = configuration_from_joints(joint_positions(psi))
        assert np.allclose(est[0:6:2], psi[0:6:2], atol=1e-9)
        wrap = np.remainder(est[1:6:2] - psi[1:6:2] + math.pi, 2 * math.pi) - math.pi
        assert np.allclose(wrap, 0.0, atol=1e-9)
        assert est[6] == pytest.approx(psi[6])


def test_inverse_uses_the_guess_for_the_branch_and_the_delta_unwrap():
    psi = np.array([2.3, 4.0, 0.4, -1.0, HP + 0.6, 7.0, 3.0])  # theta > pi/2, delta > pi
    q = joint_positions(psi)
    est = configuration_from_joints(q, psi + 0.05)
    assert np.allclose(est, psi, atol=1e-9)


def test_inverse_keeps_delta_of_the_guess_for_straight_segments():
    psi = np.array([HP, 0.9, 0.5, 0.1, HP, -2.0, 0.0])
    est = configuration_from_joints(joint_positions(psi), psi)
    assert est[0] == pytest.approx(HP) and est[1] == pytest.approx(0.9)
    assert est[5] == pytest.approx(-2.0)


def test_inverse_is_least_squares_for_inconsistent_measurements():
    rng = np.random.default_rng(23)
    psi = np.array([1.0, 0.5, 0.7, -1.5, 1.3, 2.0, 1.0])
    q = joint_positions(psi) + rng.normal(0, 0.01, 10)
    est = configuration_from_joints(q, psi)
    res = q - joint_positions(est)
    # Normal equations of the least-squares fit: J^T r = 0 at the optimum ...
    assert np.abs(joint_jacobian(est).T @ res).max() < 1e-9
    # ... and no nearby configuration fits better.
    for _ in range(20):
        other = est + rng.normal(0, 1e-3, 7)
        assert np.linalg.norm(q - joint_positions(other)) >= np.linalg.norm(res) - 1e-12


def test_inverse_rejects_bad_input():
    with pytest.raises(ValueError):
        configuration_from_joints(np.zeros(9))
    with pytest.raises(ValueError):
        configuration_from_joints(np.r_[np.zeros(9), math.inf])
