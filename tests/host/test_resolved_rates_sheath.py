"""Sheath cases (Fig. 5.7, Eq. 5.26-5.30), the sheath guard and Algorithm 4 during retraction."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from turbot.control import (
    ControlParams,
    FixedCamera,
    IdealUnit,
    ResolvedRateController,
    ScriptedMaster,
    TeleopLoop,
    constrained_segments,
    segment_boundaries,
    sheath_case,
)
from turbot.control.sources import retraction_path
from turbot.kinematics import forward, joint_positions

HP = math.pi / 2
LENGTHS = (18.0, 20.0, 15.0)


@pytest.mark.parametrize(
    ("q_ins", "case", "constrained"),
    [
        (25.0, 1, (False, False, False)),
        (0.0, 1, (False, False, False)),  # base disk on the sheath face: free
        (-1e-12, 2, (True, False, False)),
        (-18.0, 2, (True, False, False)),
        (-18.0 - 1e-9, 3, (True, True, False)),
        (-38.0, 3, (True, True, False)),
        (-38.000001, 4, (True, True, True)),
        (-200.0, 4, (True, True, True)),
    ],
)
def test_case_boundaries_follow_fig_5_7(q_ins, case, constrained):
    assert sheath_case(q_ins, LENGTHS) == case
    assert constrained_segments(q_ins, LENGTHS) == constrained


def test_boundaries_use_the_given_lengths():
    assert segment_boundaries((26.0, 20.0, 19.0)) == (0.0, -26.0, -46.0)
    assert sheath_case(-30.0, (26.0, 20.0, 19.0)) == 3
    assert sheath_case(-30.0, (18.0, 20.0, 15.0)) == 3
    assert sheath_case(-20.0, (26.0, 20.0, 19.0)) == 2


def test_non_finite_q_ins_is_refused():
    with pytest.raises(ValueError):
        sheath_case(math.nan)
    with pytest.raises(ValueError):
        constrained_segments(math.inf)


@pytest.mark.parametrize(("q_ins", "case"), [(-9.0, 2), (-27.0, 3), (-45.0, 4)])
def test_each_case_keeps_constrained_segments_straight_and_delta_constant(q_ins, case):
    n_c = case - 1
    psi = np.array([1.2, 0.4, 1.1, -0.9, 1.3, 2.0, q_ins])
    psi[0 : 2 * n_c : 2] = HP  # constrained segments straight (as the guard leaves them)
    deltas = psi[1 : 2 * n_c : 2].copy()
    target = psi.copy()
    target[2 * n_c :: 2][:-1] -= 0.2  # free segments bend some more
    target[6] += 1.0
    p_des, R_des = forward(target)
    e0 = np.linalg.norm(forward(psi)[0] - p_des)
    ctrl = ResolvedRateController()
    for _ in range(200):
        res = ctrl.step(psi, p_des, R_des, 0.008)
        assert res.case == case
        psi = res.psi
        assert np.all(psi[0 : 2 * n_c : 2] == HP)
        assert np.all(psi[1 : 2 * n_c : 2] == deltas)
        if sheath_case(psi[6]) != case:
            break
    # The free DoFs (or v_z alone in case IV) reduce the position error.
    assert np.linalg.norm(forward(psi)[0] - p_des) < 0.8 * e0


def test_bent_constrained_segment_converges_exponentially_with_constant_delta():
    # Started inside the sheath with segment 1 bent (e.g. a measured start-up pose): Eq. 5.28
    psi = np.array([1.0, 0.7, 1.2, -0.5, 1.3, 1.0, -12.0])
    p_des, R_des = forward(psi)
    params = ControlParams(sheath_guard=False, rate_limits=None)
    ctrl = ResolvedRateController(params=params)
    errs = []
    for _ in range(50):
        res = ctrl.step(psi, p_des, R_des, 0.008)
        assert res.case == 2
        psi = res.psi
        errs.append(HP - psi[0])
        assert psi[1] == 0.7
    ratio = errs[-1] / errs[-2]
    assert ratio == pytest.approx(1.0 - params.k_d * 0.008, rel=1e-9)


def _retraction(reinitialise=True, guard=True):
    unit = IdealUnit([1.1, 0.5, 1.3, -1.0, 1.2, 2.0, 5.0])
    master = ScriptedMaster(retraction_path(depth_mm=60.0, duration_s=12.0), scale=0.5)
    loop = TeleopLoop(
        unit, master, FixedCamera(), reinitialise=reinitialise,
        params=ControlParams(sheath_guard=guard),
    )  # fmt: skip
    loop.start()
    return list(loop.run(26 * 125)), unit


def test_retraction_goes_through_all_cases_without_jumps():
    steps, unit = _retraction()
    cases = [s.case for s in steps]
    seq = [c for i, c in enumerate(cases) if i == 0 or c != cases[i - 1]]
    assert seq[:4] == [1, 2, 3, 4] and seq[4:6] == [3, 2]
    psi = np.array([s.psi for s in steps])
    dt = 1 / 125
    # Bounded steps everywhere, case switches included: every actuator moves at most its
    # Table 4.1 speed (insertion 20 mm/s) per step, plus the guard's snap to straight
    # (<= r * 1e-3 mm); bending-plane angles at most 2 pi rad/s.
    q = np.array([joint_positions(x) for x in psi])
    dq = np.abs(np.diff(q, axis=0)).max(axis=0)
    limits = np.array([4.7] * 6 + [9.4] * 3 + [20.0])
    assert np.all(dq <= limits * dt * (1 + 1e-9) + 1.725e-3)
    assert np.abs(np.diff(psi[:, 1:6:2], axis=0)).max() <= 2 * math.pi * dt * (1 + 1e-9)
    # The firmware's rule holds in every setpoint sent: constrained segments exactly straight.
    for q in unit.setpoints:
        for i, c in enumerate(constrained_segments(q[6])):
            if c:
                assert q[2 * i] == HP


def test_without_the_guard_bent_segments_enter_the_sheath():
    # The seed's behaviour (k_d convergence after entry) would violate the firmware rule,
    # which is why the guard exists.
    _steps, unit = _retraction(guard=False)
    bent_inside = sum(
        1
        for q in unit.setpoints
        for i, c in enumerate(constrained_segments(q[6]))
        if c and abs(q[2 * i] - HP) > 1e-3
    )
    assert bent_inside > 0


def test_algorithm_4_removes_the_error_jump_when_the_task_is_promoted():
    def errors_after_promotion(reinit):
        steps, _ = _retraction(reinitialise=reinit)
        out = {}
        for prev, cur in itertools.pairwise(steps):
            if (prev.case, cur.case) in ((4, 3), (3, 2)):
                out[(prev.case, cur.case)] = (cur.result.delta_p_mm, cur.result.delta_o_rad)
        return out, [s.reinit for s in steps if s.reinit]

    with_reinit, msgs = errors_after_promotion(True)
    without, none = errors_after_promotion(False)
    assert msgs == ["IV->III: positions re-initialised", "III->II: orientations re-initialised"]
    assert none == []
    # IV -> III: the position error is reset (it was tens of mm: v_z-only tracking in IV).
    assert with_reinit[(4, 3)][0] < 0.1 < 5.0 < without[(4, 3)][0]
    # III -> II: the orientation error is reset (position-only tracking in III).
    assert with_reinit[(3, 2)][1] < 1e-6 < math.radians(10) < without[(3, 2)][1]
