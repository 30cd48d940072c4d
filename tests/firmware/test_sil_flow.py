"""Lockstep SIL through CAN frames only: homing, then a jog, then a streamed
configuration, checked against the plant's truth (its "magnetic tracker")."""

from __future__ import annotations

import math

import pytest
from turbot import sil
from turbot.profile import joint_profile

try:
    sil.load_library()
except sil.SilLibraryMissingError as exc:  # the lead's CI builds it first
    pytest.skip(f"SIL library not built: {exc}", allow_module_level=True)

HALF_PI = math.pi / 2
POWER_UP_MM = [0.4, -0.3, 0.1, 0.6, -0.5, 0.2, 1.2, -0.9, 0.5, 3.0]


@pytest.fixture(scope="module")
def unit() -> sil.SilUnit:
    u = sil.SilUnit(seed=11, initial_backbone_mm=POWER_UP_MM)
    assert u.state == "PREOP"
    return u


def test_homing(unit: sil.SilUnit) -> None:
    assert unit.home(), (unit.state, unit.faults())
    results = [r for r in unit.results() if r["command_id"] == 8]
    assert results and results[0]["result"] == 0  # HOMING_COMMAND accepted
    assert unit.homed_mask == 0x3FF
    # Homing status: sent while homing (one joint per 10 ms) and once at the end.
    status = unit.recv("HOMING_STATUS")
    finals = {f.signals["joint_index"]: f for f in status if f.signals["phase"] == 5}
    assert sorted(finals) == list(range(10))
    assert all(f.signals["progress_pct"] == pytest.approx(100.0) for f in finals.values())
    assert all(f.signals["result"] == 0 for f in finals.values())
    assert len(status) > 100
    # Backbones at q = 0, insertion where it was. The pots read the nuts (they
    # sit in the actuation modules, seed 4.4.2.2; the bridge's play is
    # downstream), so homing references the nut: encoder at zero within
    # microns, the true nut within the pot's linearity (0.1 % of 12 / 14 mm).
    # The backbone is within b/2 of the nut, and never on the backward face:
    # homing ends every backbone with a forward approach over more than its
    # play (compensation off here, so it stops wherever the lumen friction
    # holds it on the way; tests/firmware/test_sil_homing_straight.py).
    for j in range(9):
        half_gap = 0.5 * joint_profile(j)["backlash_mm"]
        jp = joint_profile(j)
        linearity = 0.01 * jp["pot_linearity_pct_fs"] * jp["pot_range_mm"]
        assert abs(unit.measured_mm(j)) < 0.003, j
        assert abs(unit.motor_side_mm(j) - unit.measured_mm(j)) <= linearity + 0.001, j
        gap = unit.backbone_mm(j) - unit.motor_side_mm(j)
        assert abs(gap) <= half_gap + 1e-6, j
        assert gap < half_gap - 0.05, j
    assert unit.backbone_mm(9) == pytest.approx(POWER_UP_MM[9], abs=1e-6)
    assert unit.measured_mm(9) == pytest.approx(POWER_UP_MM[9], abs=0.2)


def test_jog(unit: sil.SilUnit) -> None:
    unit.enable()
    assert unit.state == "ENABLED"
    unit.results()
    target = 1.0
    unit.send("JOINT_SETPOINT", joint_index=3, target_mm=target, speed_limit_mm_s=2.0)
    unit.step(2)
    (ack,) = unit.results()
    assert (ack["command_id"], ack["result"], ack["detail"]) == (7, 0, 3)
    # Trapezoid at 2 mm/s: 0.5 s + 40 ms of acceleration.
    unit.step(300)
    assert unit.setpoint_velocity_mm_s(3) == pytest.approx(2.0, abs=1e-4)
    assert unit.step_until(lambda u: u.target_reached(3), 1.0)
    unit.step(100)
    assert unit.measured_mm(3) == pytest.approx(target, abs=0.0013)
    # Uncompensated (backlash_mode 0), the backbone trails the nut by the
    # half-gap of the play: the nut's face drags it, 0.33 mm of 0.66 mm on
    # segment 2 (within the few um the line friction lets the backbone lag).
    half_gap = 0.5 * joint_profile(3)["backlash_mm"]
    assert unit.motor_side_mm(3) - unit.backbone_mm(3) == pytest.approx(half_gap, abs=0.005)
    # JOINT_STATUS reports it (round-robin, 10 ms per round).
    unit.recv()
    unit.step(20)
    status = [f.signals for f in unit.recv("JOINT_STATUS") if f.signals["joint_index"] == 3]
    assert len(status) == 2
    # Sent up to 10 ms ago: the encoder may have dithered by one count since.
    jp = joint_profile(3)
    count_mm = jp["lead_mm_per_rev"] / (jp["encoder_counts_per_motor_rev"] * jp["gear_ratio"])
    assert status[-1]["position_mm"] == pytest.approx(unit.measured_mm(3), abs=count_mm + 1e-5)
    assert status[-1]["homed"] == 1 and status[-1]["enabled"] == 1
    assert status[-1]["target_reached"] == 1 and status[-1]["pot_encoder_ok"] == 1
    unit.send("JOINT_SETPOINT", joint_index=3, target_mm=0.0, speed_limit_mm_s=0.0)
    unit.step(800)
    assert unit.measured_mm(3) == pytest.approx(0.0, abs=0.0013)


def test_streaming(unit: sil.SilUnit) -> None:
    unit.results()
    q_ins = unit.setpoint_mm(9)
    # Out of the sheath first if needed, straight.
    if q_ins < 0.0:
        q_ins = 1.0
    for _ in range(100):
        unit.send_group([HALF_PI] * 3, [0.0] * 3, q_ins, period_ms=4.0)
        unit.step(4)
    # Then bend segment 2 to 60 deg at delta 30 deg at the seed's top bending
    # rate (90 deg/s), streamed at 250 Hz.
    goal = (HALF_PI - math.radians(60), math.radians(30))
    rate = math.radians(90)
    theta = HALF_PI
    while theta > goal[0]:
        theta = max(goal[0], theta - rate * 0.004)
        unit.send_group([HALF_PI, theta, HALF_PI], [0.0, goal[1], 0.0], q_ins, period_ms=4.0)
        unit.step(4)
        # Tracking at speed: encoder within a few um of the command.
        for j in (3, 4, 5):
            assert abs(unit.command_mm(j) - unit.measured_mm(j)) < 0.02
    for _ in range(75):  # hold the last group for 0.3 s (still streaming)
        unit.send_group([HALF_PI, goal[0], HALF_PI], [0.0, goal[1], 0.0], q_ins, period_ms=4.0)
        unit.step(4)
    assert unit.state == "ENABLED"
    assert not [r for r in unit.results() if r["result"] != 0]  # nothing refused
    # The joints sit on Eq. 4.1 (kappa = r) for the streamed configuration.
    q = unit.map_configuration([HALF_PI, 0.0, goal[0], goal[1], HALF_PI, 0.0, q_ins])
    for j in range(10):
        assert unit.measured_mm(j) == pytest.approx(q[j], abs=0.0013), j
    # The unit's own estimate (CONFIG_STATUS) inverts its measured joints.
    cs = [f.signals for f in unit.recv("CONFIG_STATUS") if f.signals["segment"] == 2][-1]
    assert cs["theta_rad"] == pytest.approx(goal[0], abs=2e-3)
    assert cs["delta_rad"] == pytest.approx(goal[1], abs=5e-3)
    # The plant's tracker: with kappa = r and no backlash compensation the true
    # bend falls short (seed 5.2.1: why kappa and lambda are calibrated), near
    # the commanded plane. Not on it: each backbone of segment 2 loses up to
    # the half-gap b/2 = 0.33 mm of its <= r phi = 1.81 mm travel, depending on
    # the face of the play homing and the jog above left it on, which turns the
    # plane by up to atan(b/2 / (r phi)) = 10.4 deg (measured: 5.7 deg); the
    # per-backbone line stiffness (+-15 %) adds ~2 deg.
    psi = unit.true_configuration()
    assert psi[2] > goal[0] + math.radians(3)
    half_gap = 0.5 * joint_profile(3)["backlash_mm"]
    plane_tol = math.atan(half_gap / (1.725 * (HALF_PI - goal[0]))) + math.radians(2)
    assert psi[3] == pytest.approx(goal[1], abs=plane_tol)
    # Segment 1 was never moved after homing: homing references the nuts (pots
    # on the nuts), so its backbones sit wherever the play left them, up to
    # b/2 = 0.28 mm off straight each. Three backbones at 120 deg, each off by
    # at most b/2, bend a segment by at most (2/3) (b/2) max(sum |cos|) / r =
    # (2/3) b / r = 12.4 deg (elasticity only reduces it; measured 11.1 deg).
    # A first motion takes the slack up (the compensation's job, see
    # firmware/sim/README.md "Known limits").
    b1 = joint_profile(0)["backlash_mm"]
    assert abs(psi[0] - HALF_PI) <= (2.0 / 3.0) * b1 / 1.725 + math.radians(0.5)
    # STOP: decelerate to a hold in READY.
    unit.node_control("STOP")
    unit.step(50)
    assert unit.state == "READY"


def test_group_survives_priority_reordering() -> None:
    """A late host queues two groups; a mailbox controller sends by priority, so
    the next group's SEG1 (0x0C1) overtakes this group's INS (0x181). Both
    groups must still commit, in order; a group missing a segment must not."""
    u = sil.SilUnit(seed=3)
    assert u.home()
    u.enable()
    q_ins = max(u.setpoint_mm(9), 0.0) + 1.0
    for _ in range(50):  # out of the sheath, straight
        u.send_group([HALF_PI] * 3, [0.0] * 3, q_ins, period_ms=4.0)
        u.step(4)
    u.results()
    theta = [HALF_PI - 0.10, HALF_PI - 0.20]
    c0 = u.next_counter("CONFIG_GROUP")
    c1 = u.next_counter("CONFIG_GROUP")
    for s, name in enumerate(sil.CONFIG_GROUP):
        u.send(name, counter=c0, theta_rad=theta[0] if s == 0 else HALF_PI, delta_rad=0.0)
    u.send("CONFIG_SETPOINT_SEG1", counter=c1, theta_rad=theta[1], delta_rad=0.0)
    u.send("CONFIG_SETPOINT_INS", counter=c0, q_ins_mm=q_ins, period_ms=4.0)
    for name in sil.CONFIG_GROUP[1:]:
        u.send(name, counter=c1, theta_rad=HALF_PI, delta_rad=0.0)
    u.send("CONFIG_SETPOINT_INS", counter=c1, q_ins_mm=q_ins, period_ms=4.0)
    u.step(2)
    assert not [r for r in u.results() if r["result"] != 0]
    # A group whose SEG2 never came is refused as INCOMPLETE_GROUP.
    c2 = u.next_counter("CONFIG_GROUP")
    u.send("CONFIG_SETPOINT_SEG1", counter=c2, theta_rad=HALF_PI, delta_rad=0.0)
    u.send("CONFIG_SETPOINT_SEG3", counter=c2, theta_rad=HALF_PI, delta_rad=0.0)
    u.send("CONFIG_SETPOINT_INS", counter=c2, q_ins_mm=q_ins, period_ms=4.0)
    u.step(2)
    (refusal,) = [r for r in u.results() if r["result"] != 0]
    assert refusal["result"] == u.code("INCOMPLETE_GROUP") and refusal["counter"] == c2
    # The stream goes on from the reordered group's configuration.
    for _ in range(60):
        u.send_group([theta[1], HALF_PI, HALF_PI], [0.0] * 3, q_ins, period_ms=4.0)
        u.step(4)
    assert u.state == "ENABLED" and not [r for r in u.results() if r["result"] != 0]
    q = u.map_configuration([theta[1], 0.0, HALF_PI, 0.0, HALF_PI, 0.0, q_ins])
    assert u.measured_mm(0) == pytest.approx(q[0], abs=0.002)
