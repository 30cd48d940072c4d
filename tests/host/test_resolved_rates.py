"""Resolved rates (Eq. 5.19-5.27): twist, profiles, convergence, weighting, speed limits."""

from __future__ import annotations

import math

import numpy as np
import pytest
from turbot.control import ControlParams, ResolvedRateController, SpeedProfile, desired_twist
from turbot.control.resolved_rates import ConfigLimits, joint_limit_gradient
from turbot.kinematics import forward, joint_jacobian, joint_positions

HP = math.pi / 2


def test_speed_profile_is_the_piecewise_law_of_eq_5_21():
    prof = SpeedProfile(eps=0.1, lam=4.0, v_max=10.0, v_min=2.0)
    assert prof.speed(0.05) == 0.0
    assert prof.speed(0.1) == 0.0  # within the radius (<=)
    assert prof.speed(0.1 + 1e-12) == pytest.approx(2.0)  # v_min at the radius
    assert prof.speed(0.4) == pytest.approx(10.0)  # v_max at lam * eps, continuous
    assert prof.speed(0.25) == pytest.approx(6.0)  # linear in between
    assert prof.speed(5.0) == 10.0
    with pytest.raises(ValueError):
        SpeedProfile(eps=0.1, lam=1.0, v_max=1.0, v_min=0.5)
    with pytest.raises(ValueError):
        SpeedProfile(eps=0.1, lam=2.0, v_max=1.0, v_min=2.0)


def test_desired_twist_points_at_the_goal_and_turns_z_toward_z_des():
    params = ControlParams()
    p = np.array([0.0, 0.0, 50.0])
    R = np.eye(3)
    R_des = np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])  # 90 deg about x: z_des = -y
    xi, dp, do = desired_twist(p, R, p + np.array([3.0, 4.0, 0.0]), R_des, params)
    assert dp == pytest.approx(5.0)
    assert do == pytest.approx(HP)
    assert np.allclose(xi[:3] / np.linalg.norm(xi[:3]), [0.6, 0.8, 0.0])
    assert np.linalg.norm(xi[:3]) == pytest.approx(params.position.v_max)
    # theta_hat = z x z_des / |z x z_des| (Eq. 5.19)
    assert np.allclose(xi[3:] / np.linalg.norm(xi[3:]), np.cross([0, 0, 1.0], R_des[:, 2]))
    # Converged: zero twist.
    xi0, _, _ = desired_twist(p, R, p + 1e-3, R, params)
    assert np.allclose(xi0, 0.0)


def _converge(ctrl, psi, p_des, R_des, dt=0.008, n=4000):
    prm = ctrl.params
    for _ in range(n):
        res = ctrl.step(psi, p_des, R_des, dt)
        psi = res.psi
        if res.delta_p_mm <= prm.position.eps and res.delta_o_rad <= prm.orientation.eps:
            return psi, res
    return psi, res


def test_converges_to_reachable_poses_within_eps_p_and_eps_o():
    rng = np.random.default_rng(40)
    for _ in range(4):
        target = np.r_[rng.uniform(0.7, 1.4, 3), rng.uniform(2, 15)]
        target = target[[0, 3, 1, 3, 2, 3, 3]]
        target[1:6:2] = rng.uniform(-math.pi, math.pi, 3)
        p_des, R_des = forward(target)
        ctrl = ResolvedRateController()
        psi0 = np.array([1.3, 0.2, 1.2, -0.4, 1.4, 1.0, 8.0])
        psi, res = _converge(ctrl, psi0, p_des, R_des)
        p, R = forward(psi)
        assert np.linalg.norm(p - p_des) <= ctrl.params.position.eps
        assert math.acos(min(1.0, R[:, 2] @ R_des[:, 2])) <= ctrl.params.orientation.eps
        assert res.case == 1


def test_roll_about_the_tool_axis_is_not_part_of_the_task():
    # A desired pose differing only by roll about z_g4 is already converged (Eq. 5.23).
    psi = np.array([1.2, 0.3, 1.1, -0.8, 1.3, 2.0, 5.0])
    p, R = forward(psi)
    c, s = math.cos(0.7), math.sin(0.7)
    R_roll = R @ np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])
    res = ResolvedRateController().step(psi, p, R_roll, 0.008)
    assert np.allclose(res.psi_dot, 0.0)


def test_actuator_speeds_stay_within_table_4_1():
    # Ask for far more than the actuators give (100 mm/s, 5 rad/s): the rates are scaled.
    fast = ControlParams(
        position=SpeedProfile(eps=0.05, lam=5.0, v_max=100.0, v_min=1.0),
        orientation=SpeedProfile(eps=0.01, lam=5.0, v_max=5.0, v_min=0.05),
    )
    ctrl = ResolvedRateController(params=fast)
    psi = np.array([1.4, 0.2, 1.5, -0.4, 1.45, 1.0, 8.0])
    p_des, R_des = forward(np.array([0.5, 2.0, 0.6, 1.0, 0.9, -2.0, 12.0]))
    limits = np.array([4.7] * 6 + [9.4] * 3 + [20.0])
    scaled = 0
    for _ in range(300):
        res = ctrl.step(psi, p_des, R_des, 0.008)
        qdot = joint_jacobian(psi) @ res.psi_dot
        assert np.all(np.abs(qdot) <= limits * (1 + 1e-9))
        assert np.all(np.abs(res.psi_dot[1:6:2]) <= 2 * math.pi * (1 + 1e-9))
        scaled += res.rate_scale < 1.0
        psi = res.psi
    assert scaled > 0  # the limits were active, so the check above is not vacuous


def test_joint_limit_gradient_is_zero_mid_range_and_grows_at_limits():
    lim = ConfigLimits()
    g_mid = joint_limit_gradient([HP, 5.0, HP, -5.0, HP, 0.0, 0.0], lim)
    assert np.allclose(g_mid, 0.0)
    g = joint_limit_gradient([0.01, 0, HP, 0, math.pi - 0.01, 0, 59.0], lim)
    assert g[0] < -1e3 and g[4] > 1e3 and g[6] > 10.0
    assert g[1] == g[3] == g[5] == 0.0  # bending-plane angles are unlimited


def test_joint_limit_weighting_keeps_theta_off_its_limit():
    # A target that pulls segment 1 toward theta = 0 (90 deg bend): with weighting the
    # limit is approached more slowly than without.
    psi0 = np.array([0.25, 0.0, 1.3, 0.0, 1.3, 0.0, 10.0])
    p_des, R_des = forward(np.array([-0.4, 0.0, 1.3, 0.0, 1.3, 0.0, 10.0]))

    def min_theta(weighting):
        ctrl = ResolvedRateController(params=ControlParams(joint_limit_weighting=weighting))
        psi = psi0.copy()
        lowest = math.inf
        for _ in range(150):
            psi = ctrl.step(psi, p_des, R_des, 0.008).psi
            lowest = min(lowest, psi[0])
        return lowest

    assert min_theta(True) > min_theta(False)


def test_step_rejects_bad_dt_and_configuration():
    ctrl = ResolvedRateController()
    p, R = forward([HP, 0] * 3 + [0])
    with pytest.raises(ValueError):
        ctrl.step([HP, 0] * 3 + [0], p, R, 0.0)
    with pytest.raises(ValueError):
        ctrl.step([HP, 0] * 3, p, R, 0.01)


def test_straight_robot_can_bend_out_of_its_current_plane():
    # Homed robot: straight, delta = 0.  Turning the tip about x needs bending in the plane
    # delta = +-pi/2, which the (theta, delta) Jacobian cannot express at u = 0.
    psi0 = np.array([HP, 0.0, HP, 0.0, HP, 0.0, 20.0])
    p0, _ = forward(psi0)
    c, s = math.cos(0.5), math.sin(0.5)
    R_des = np.array([[1.0, 0, 0], [0, c, -s], [0, s, c]])

    def final_error(reparam):
        ctrl = ResolvedRateController(params=ControlParams(straight_reparam_rad=reparam))
        psi = psi0.copy()
        qs = [joint_positions(psi)]
        for _ in range(400):
            res = ctrl.step(psi, p0, R_des, 0.008)
            psi = res.psi
            qs.append(joint_positions(psi))
        return res.delta_o_rad, psi, np.array(qs)

    err, psi, qs = final_error(1e-5)
    assert err <= math.radians(0.5)
    assert abs(psi[1] - 0.0) > 1.0  # a new bending plane was taken ...
    # ... without a joint jump: every actuator within its Table 4.1 speed at every step.
    limits = np.array([4.7] * 6 + [9.4] * 3 + [20.0])
    assert np.all(np.abs(np.diff(qs, axis=0)).max(axis=0) <= limits * 0.008 * (1 + 1e-9))
    stuck, psi_stuck, _ = final_error(0.0)  # without the re-parametrisation: no motion at all
    assert stuck == pytest.approx(0.5, abs=1e-9)
    assert np.array_equal(psi_stuck, psi0)
