"""Minimal-occlusion resolver of chapter 7 (Eq. 7.2-7.19, Algorithm 5)."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from turbot.control import ControlParams, ResolvedRateController
from turbot.control.occlusion import (
    Endoscope,
    MinimalOcclusionResolver,
    OcclusionParams,
    conical_coordinates,
    elastic_energy_gradient,
    endoscope_center_distance,
    endoscope_rate,
    potential_gradient,
    psp_forces_and_jacobians,
    repulsive_force,
    simulate_algorithm5,
    visual_occlusion_index,
    voi_formula,
)
from turbot.kinematics import RobotGeometry, forward, jacobian

HP = math.pi / 2
G7 = RobotGeometry(lengths_mm=(26.0, 20.0, 19.0))
BETA = math.radians(27.5)


def c_posture(bend_deg=15.0):
    return np.array([HP - math.radians(bend_deg), math.pi] * 3 + [0.0])


def test_conical_coordinates_eq_7_8_7_9():
    z = 40.0
    d, r = conical_coordinates(np.array([0.0, 0.0, z]), BETA)  # on the axis
    assert d == pytest.approx(-z * math.sin(BETA)) and r == pytest.approx(z * math.cos(BETA))
    rho = z * math.tan(BETA)  # on the cone surface
    d, r = conical_coordinates(np.array([rho * 0.6, rho * 0.8, z]), BETA)
    assert d == pytest.approx(0.0, abs=1e-12) and r == pytest.approx(z / math.cos(BETA))


def test_lens_models_agree_at_gamma_0_and_differ_when_rolling():
    phys, printed = Endoscope(), Endoscope(lens_model="printed")
    for e in (phys, printed):
        lens, axis = e.axis_world(0.0)
        assert np.allclose(lens, [0.0, 4.47, 0.0])
        assert np.allclose(axis, [-math.sin(math.radians(30)), 0.0, math.cos(math.radians(30))])
    # Physical: the endoscope rolls about its own axis, the lens stays put.
    assert np.allclose(phys.axis_world(0.7)[0], [0.0, 4.47, 0.0])
    # Printed Eq. 7.7: the lens orbits the robot channel at radius d_o.
    lens = printed.axis_world(0.7)[0]
    assert np.linalg.norm(lens[:2]) == pytest.approx(4.47) and not np.allclose(lens, [0, 4.47, 0])
    with pytest.raises(ValueError):
        Endoscope(lens_model="other")


def test_repulsive_force_field_eq_7_10_7_11():
    e, prm = Endoscope(), OcclusionParams()
    R, t = e.lens_transform(0.0)

    def world(p_lens):
        return R.T @ (np.asarray(p_lens) - t)

    r_star = prm.r_star_mm
    on_face = world([r_star * math.sin(BETA), 0.0, r_star * math.cos(BETA)])  # d = 0, r = r*
    f = repulsive_force(on_face, e, 0.0, prm)
    assert np.linalg.norm(f) == pytest.approx(prm.f_star_n)
    # Direction: the outward normal, i.e. the gradient of d (pushes the psp out of the cone).
    h = 1e-6
    grad = np.array(
        [
            (conical_coordinates(R @ (on_face + h * ei) + t, BETA)[0]
             - conical_coordinates(R @ (on_face - h * ei) + t, BETA)[0]) / (2 * h)
            for ei in np.eye(3)
        ]
    )  # fmt: skip
    assert np.allclose(f / np.linalg.norm(f), grad / np.linalg.norm(grad), atol=1e-6)
    # Beyond the distance of influence, and behind the lens: no force.
    far = world([(r_star + 1) * math.sin(BETA) * 3, 0.0, r_star * math.cos(BETA)])
    assert np.allclose(repulsive_force(far, e, 0.0, prm), 0.0)
    assert np.allclose(repulsive_force(world([0.0, 0.0, -5.0]), e, 0.0, prm), 0.0)
    # Deeper inside is pushed harder.
    inside = world([0.0, 0.0, r_star])
    assert np.linalg.norm(repulsive_force(inside, e, 0.0, prm)) > prm.f_star_n


def test_elastic_energy_gradient_matches_eq_7_2():
    prm = OcclusionParams()
    k = [
        (prm.primary_ei_n_mm2 + 3 * prm.secondary_ei_n_mm2) / (2 * length) / 1000.0
        for length in G7.lengths_mm
    ]

    def energy(psi):
        return sum((HP - psi[2 * i]) ** 2 * k[i] for i in range(3))

    psi = np.array([0.8, 1.0, 2.0, -1.0, 1.2, 0.3, 5.0])
    g = elastic_energy_gradient(psi, G7, prm)
    h = 1e-6
    for j in range(7):
        a, b = psi.copy(), psi.copy()
        a[j] += h
        b[j] -= h
        assert g[j] == pytest.approx((energy(a) - energy(b)) / (2 * h), abs=1e-9)


def test_force_part_of_the_gradient_is_the_virtual_work_eq_7_3_7_4():
    e, prm = Endoscope(), OcclusionParams()
    psi = c_posture()
    _pos, forces, _ = psp_forces_and_jacobians(psi, 0.0, G7, e, prm)
    assert np.any(np.linalg.norm(forces, axis=1) > 0)  # the C posture is in the view

    def work(x):  # frozen forces: dW/dpsi = sum J^T f
        p2, _, _ = psp_forces_and_jacobians(x, 0.0, G7, e, prm)
        return float(np.sum(forces * p2))

    grad = potential_gradient(psi, 0.0, geometry=G7, endoscope=e, params=prm)
    force_part = elastic_energy_gradient(psi, G7, prm) - grad
    h = 1e-6
    for j in range(7):
        a, b = psi.copy(), psi.copy()
        a[j] += h
        b[j] -= h
        dw = (work(a) - work(b)) / (2 * h)  # N mm per rad (N per mm for q_ins)
        expected = dw if j == 6 else dw / 1000.0  # internal unit: metres
        assert force_part[j] == pytest.approx(expected, rel=1e-6, abs=1e-9)


@pytest.mark.parametrize("model", ["physical", "printed"])
def test_endoscope_rate_is_the_gradient_of_eq_7_17(model):
    e, prm = Endoscope(lens_model=model), OcclusionParams()
    p = np.array([-18.0, 9.0, 45.0])
    for gamma in (-0.4, 0.0, 0.3):
        h = 1e-6
        d_dg = (
            endoscope_center_distance(p, gamma + h, e) - endoscope_center_distance(p, gamma - h, e)
        ) / (2 * h)
        assert endoscope_rate(p, gamma, e, prm) == pytest.approx(
            -prm.eta2 * d_dg / 1000.0, rel=1e-6
        )
    # d_c is the distance of the tip from the view axis.
    lens, axis = e.axis_world(0.2)
    v = p - lens
    assert endoscope_center_distance(p, 0.2, e) == pytest.approx(
        np.linalg.norm(v - (v @ axis) * axis)
    )


def test_voi_formula_eq_7_19():
    assert voi_formula(2 * BETA, BETA, 10.0, 40.0) == pytest.approx(1 - (10 / 40) ** 3)
    assert voi_formula(5.0, BETA, 0.0, 40.0) == pytest.approx(1.0)  # saturated at 2 beta
    assert voi_formula(0.0, BETA, 0.0, 40.0) == 0.0
    vals = [voi_formula(n, BETA, 5.0, 40.0) for n in np.linspace(0.01, 2 * BETA, 20)]
    assert all(b > a for a, b in itertools.pairwise(vals))
    assert voi_formula(0.5, BETA, 50.0, 40.0) == 0.0  # tip nearer than the entry


def test_voi_is_zero_when_the_robot_is_out_of_view():
    e = Endoscope()
    # Bent away from the view axis (toward +x): nothing in the cone.
    psi = np.array([HP - 0.6, 0.0, HP - 0.6, 0.0, HP, 0.0, 0.0])
    assert visual_occlusion_index(psi, 0.0, geometry=G7, endoscope=e) == 0.0
    assert visual_occlusion_index(c_posture(), 0.0, geometry=G7, endoscope=e) > 0.2


def test_minimal_occlusion_reduces_voi_against_minimum_norm_while_holding_the_tip():
    psi0 = c_posture()
    p0, R0 = forward(psi0, geometry=G7)
    kw = dict(geometry=G7, endoscope=Endoscope(), rotate_endoscope=False, voi_every=100)
    pot = simulate_algorithm5(psi0, lambda t: (p0, R0), 0.6, **kw)
    norm = simulate_algorithm5(psi0, lambda t: (p0, R0), 0.6, minimal_occlusion=False, **kw)
    assert pot.voi[-1] < 0.7 * norm.voi[-1]
    assert pot.position_error_mm.max() < 0.1
    assert pot.orientation_error_rad.max() < math.radians(0.5)


def test_exact_projector_keeps_the_gradient_out_of_the_task():
    psi = c_posture()
    J = jacobian(psi, geometry=G7)
    xi = np.array([1.0, -2.0, 0.5, 0.0, 0.1, 0.0])
    exact = MinimalOcclusionResolver(geometry=G7)  # default: exact projector
    printed = MinimalOcclusionResolver(geometry=G7, params=OcclusionParams(projector_eps=None))
    none = MinimalOcclusionResolver(geometry=G7, params=OcclusionParams(eta1=0.0))
    base = J @ none.rates(J, xi, psi, 0.0)
    null_motion = np.abs(exact.rates(J, xi, psi, 0.0) - none.rates(J, xi, psi, 0.0)).max()
    assert null_motion > 10.0  # a real null-space motion ...
    assert np.abs(J @ exact.rates(J, xi, psi, 0.0) - base).max() < 1e-6 * null_motion
    # Eq. 7.14 as printed (the same regularised J^+ in the projector) leaks into the task
    # more than the whole task velocity (|xi| ~ 2.3 mm/s).
    assert np.abs(J @ printed.rates(J, xi, psi, 0.0) - base).max() > 3.0


def test_controller_uses_the_resolver_and_rolls_the_endoscope():
    psi = np.array([1.2, math.pi, 1.3, math.pi, 1.25, math.pi, 5.0])
    p, R = forward(psi)
    free = ControlParams(rate_limits=None)  # compare unscaled rates
    ctrl = ResolvedRateController(occlusion=MinimalOcclusionResolver(), params=free)
    no_grad = MinimalOcclusionResolver(params=OcclusionParams(eta1=0.0))
    ref = ResolvedRateController(occlusion=no_grad, params=free)
    target = p + np.array([2.0, 1.0, 0.0])
    r_occ = ctrl.step(psi, target, R, 0.004)
    r_ref = ref.step(psi, target, R, 0.004)
    assert np.abs(r_occ.psi_dot - r_ref.psi_dot).max() > 1.0  # null-space motion added
    assert ctrl.gamma_rad != 0.0  # Eq. 7.16 integrated
    # ... and the reduced 5-DoF task velocity (Eq. 5.24/5.25) is unchanged.
    J = jacobian(psi)
    Jt = np.vstack([R.T @ J[:3], (R.T @ J[3:])[:2]])
    assert np.allclose(Jt @ r_occ.psi_dot, Jt @ r_ref.psi_dot, atol=1e-4)
