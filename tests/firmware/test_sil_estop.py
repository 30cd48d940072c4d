"""E-stop: drives off within the tick the frame arrives in, TX flushed,
pending motion discarded, release only into FAULT."""

from __future__ import annotations

import pytest
from turbot import sil

try:
    sil.load_library()
except sil.SilLibraryMissingError as exc:  # the lead's CI builds it first
    pytest.skip(f"SIL library not built: {exc}", allow_module_level=True)


@pytest.fixture()
def moving() -> sil.SilUnit:
    # The stage out of the sheath (a backbone jog bends segment 1, refused
    # while its base is inside).
    u = sil.SilUnit(seed=5, initial_backbone_mm=[0.0] * 9 + [5.0])
    assert u.home()
    u.enable()
    u.send("JOINT_SETPOINT", joint_index=0, target_mm=1.5, speed_limit_mm_s=0.0)
    u.step(200)
    assert abs(u.setpoint_velocity_mm_s(0)) > 4.0
    assert u.plant_enabled and abs(u.plant_duty(0)) > 0.5
    return u


@pytest.mark.parametrize("broadcast", [True, False])
@pytest.mark.parametrize("payload", [b"", b"\x01", b"\xff" * 8])
def test_estop_same_tick(moving: sil.SilUnit, broadcast: bool, payload: bytes) -> None:
    u = moving
    flushed = u.tx_flushed
    tick = u.ticks
    u.estop(broadcast=broadcast, data=payload)
    u.step(1, chunk=1)
    assert u.ticks == tick + 1
    assert u.state == "ESTOP"
    assert not u.drives_powered
    assert not u.plant_enabled
    assert all(u.plant_duty(j) == 0.0 for j in range(10))
    assert u.tx_flushed >= flushed
    reports = [f.signals for f in u.recv("FAULT_REPORT")]
    assert any(r["code"] == u.code("ESTOP") and r["active"] == 1 for r in reports)
    # Everything but the release is refused with ESTOP_ACTIVE.
    u.results()
    u.send("JOINT_SETPOINT", joint_index=0, target_mm=0.0, speed_limit_mm_s=0.0)
    u.node_control("CLEAR_FAULTS")
    u.step(2)
    assert [r["result"] for r in u.results()] == [u.code("ESTOP_ACTIVE")] * 2
    # Release: FAULT with ESTOP latched, drives still off; CLEAR_FAULTS: READY,
    # holding where the joints stopped (the jog does not resume).
    u.node_control("ESTOP_RELEASE")
    u.step(2)
    assert u.state == "FAULT" and not u.drives_powered
    assert (u.code("ESTOP"), 255) in u.faults()
    u.node_control("CLEAR_FAULTS")
    u.step(2)
    assert u.state == "READY" and u.drives_powered
    here = u.measured_mm(0)
    u.step(300)
    assert u.measured_mm(0) == pytest.approx(here, abs=0.01)
    assert u.measured_mm(0) < 1.4


def test_other_node_estop_is_ignored(moving: sil.SilUnit) -> None:
    moving.inject(2, b"\x00")  # node 2's e-stop
    moving.step(1, chunk=1)
    assert moving.state == "ENABLED" and moving.drives_powered
