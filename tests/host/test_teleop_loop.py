"""Teleoperation loop: eye-to-hand mapping (Alg. 3), scripted sources, the ideal unit."""

from __future__ import annotations

import math

import numpy as np
import pytest
from turbot.control import (
    C_R_MB,
    EyeToHandMapper,
    FixedCamera,
    IdealUnit,
    MasterSample,
    ScriptedMaster,
    TeleopLoop,
    TrackedCamera,
    camera_rotation,
)
from turbot.control.sources import (
    axis_angle,
    circle_path,
    quaternion_to_rotation,
    retroflexion_path,
    rotation_to_quaternion,
)
from turbot.kinematics import forward

HP = math.pi / 2


def test_quaternion_conversions_round_trip():
    rng = np.random.default_rng(50)
    for _ in range(20):
        R = axis_angle(rng.normal(size=3), rng.uniform(-3.1, 3.1))
        assert np.allclose(quaternion_to_rotation(rotation_to_quaternion(R)), R, atol=1e-12)
    R = axis_angle([1.0, 0, 0], math.pi)  # the w = 0 branch
    assert np.allclose(quaternion_to_rotation(rotation_to_quaternion(R)), R, atol=1e-12)


def test_eq_5_11_camera_rotation_from_markers():
    g0_R_gm = axis_angle([0, 0, 1.0], 0.3)
    tb_R_gm = axis_angle([1.0, 1.0, 0], 0.7)
    tb_R_cm = axis_angle([0, 1.0, 1.0], -0.4)
    cm_R_c = axis_angle([1.0, 0, 0], 0.2)
    expected = g0_R_gm @ tb_R_gm.T @ tb_R_cm @ cm_R_c
    assert np.allclose(camera_rotation(g0_R_gm, tb_R_gm, tb_R_cm, cm_R_c), expected)
    cam = TrackedCamera(lambda t: (tb_R_gm, tb_R_cm), g0_R_gm=g0_R_gm, cm_R_c=cm_R_c)
    assert np.allclose(cam.rotation(0.0), expected)


def test_eye_to_hand_maps_master_axes_into_the_camera_frame():
    # Eq. 5.13: master y -> camera x, master z -> camera y, master x -> camera z.  With a
    # camera rotated 90 deg about G0's z, camera x is G0's y.
    g0_R_c = axis_angle([0, 0, 1.0], HP)
    m = EyeToHandMapper(scale=0.5)
    p_s, R_s = np.array([1.0, 2.0, 50.0]), np.eye(3)
    m.update(np.zeros(3), np.eye(3), True, g0_R_c, p_s, R_s, 1)  # engage
    p_des, R_des = m.update(np.array([0, 4.0, 0]), np.eye(3), True, g0_R_c, p_s, R_s, 1)
    assert np.allclose(p_des, p_s + 0.5 * g0_R_c @ np.array([4.0, 0, 0]))
    assert np.allclose(p_des - p_s, [0, 2.0, 0])
    # A master roll about its x axis (the camera's viewing axis) rolls the tip about the
    # camera z axis expressed in G0 (Eq. 5.16).
    _, R_des = m.update(np.zeros(3), axis_angle([1.0, 0, 0], 0.3), True, g0_R_c, p_s, R_s, 1)
    assert np.allclose(R_des, axis_angle(g0_R_c @ C_R_MB @ [1.0, 0, 0], 0.3))


def test_engagement_stores_initial_poses_and_release_disengages():
    m = EyeToHandMapper()
    assert m.update(np.ones(3), np.eye(3), False, np.eye(3), np.zeros(3), np.eye(3), 1) is None
    out = m.update(np.ones(3), np.eye(3), True, np.eye(3), np.array([0, 0, 40.0]), np.eye(3), 1)
    assert out is not None and np.allclose(out[0], [0, 0, 40.0])  # no jump on engage
    assert m.update(np.ones(3), np.eye(3), False, np.eye(3), np.zeros(3), np.eye(3), 1) is None
    assert not m.engaged


def run_loop(path, psi0, seconds, **kw):
    unit = IdealUnit(psi0)
    loop = TeleopLoop(unit, ScriptedMaster(path, scale=0.5), FixedCamera(), **kw)
    loop.start()
    return list(loop.run(int(seconds * 125))), unit


def test_circle_script_is_tracked():
    psi0 = [1.3, 0.5, 1.4, -1.0, 1.3, 2.0, 10.0]
    steps, unit = run_loop(circle_path(radius_mm=5.0, period_s=8.0), psi0, 8.0)
    p0 = forward(psi0)[0]
    tips = np.array([forward(s.psi)[0] for s in steps[::10]])
    # The tip goes round a 5 mm circle in the x-y plane of G0 (normal z) through p0.
    assert np.ptp(tips[:, 0]) == pytest.approx(10.0, abs=0.5)
    assert np.ptp(tips[:, 1]) == pytest.approx(10.0, abs=0.5)
    assert np.abs(tips[:, 2] - p0[2]).max() < 0.3
    assert max(s.result.delta_p_mm for s in steps) < 0.3  # lag behind the moving target
    assert len(unit.setpoints) == len(steps)


def test_retroflexion_toward_the_bladder_neck():
    psi0 = [HP, 0.0, HP, 0.0, HP, 0.0, 20.0]
    steps, _ = run_loop(retroflexion_path(angle_rad=math.radians(110), duration_s=8.0), psi0, 10.0)
    p0 = forward(psi0)[0]
    p, R = forward(steps[-1].psi)
    assert R[2, 2] < math.cos(math.radians(100))  # the tip looks back toward the sheath
    assert np.linalg.norm(p - p0) < 0.1  # while the tip stays put
    assert steps[-1].result.delta_o_rad < math.radians(1.0)


def test_disengaged_master_holds_the_setpoint():
    psi0 = np.array([1.3, 0.5, 1.4, -1.0, 1.3, 2.0, 10.0])
    path = circle_path(radius_mm=5.0, period_s=4.0)
    # Engagement from t = 1 s: before that the setpoint is the measured configuration.
    unit2 = IdealUnit(psi0)
    loop = TeleopLoop(unit2, ScriptedMaster(path, engage_at_s=1.0), FixedCamera())
    loop.start()
    out = list(loop.run(250))
    assert all(not s.engaged and np.array_equal(s.psi, psi0) for s in out[:125])
    assert out[-1].engaged and not np.array_equal(out[-1].psi, psi0)


class _SilentMaster:
    def read(self, now_s):
        return None


def test_no_master_sample_means_hold():
    psi0 = np.array([1.3, 0.5, 1.4, -1.0, 1.3, 2.0, 10.0])
    unit = IdealUnit(psi0)
    loop = TeleopLoop(unit, _SilentMaster(), FixedCamera())
    loop.start()
    assert all(np.array_equal(s.psi, psi0) and not s.engaged for s in loop.run(10))


def test_ideal_unit_validates_setpoints():
    unit = IdealUnit()
    with pytest.raises(ValueError):
        unit.send_setpoint(np.zeros(6))
    with pytest.raises(ValueError):
        unit.send_setpoint(np.full(7, math.nan))
    unit.send_setpoint(np.arange(7.0))
    assert np.array_equal(unit.read_measured(), np.arange(7.0))


def test_master_sample_rotation_property():
    s = MasterSample(1, 0.0, np.zeros(3), np.array([math.cos(0.5), 0, 0, math.sin(0.5)]), True)
    assert np.allclose(s.rotation, axis_angle([0, 0, 1.0], 1.0))
