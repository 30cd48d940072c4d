"""The lockstep SIL as a python-can bus: the interface is registered, time is
the unit's and passes only when waited on, runs are deterministic."""

from __future__ import annotations

import can
import pytest
from turbot import operations
from turbot.sil_bus import SilBus
from turbot.supervisor import NodeState, Supervisor

from tests.sil_rig import Rig


def test_registered_as_a_python_can_interface() -> None:
    heartbeat = (16 << 6) | 3  # UNIT_HEARTBEAT (function 16) of node 3
    bus = can.Bus(
        interface="turbot-sil",
        seed=2,
        node_id=3,
        can_filters=[{"can_id": heartbeat, "can_mask": 0x7FF}],
    )
    try:
        assert isinstance(bus, SilBus)
        assert bus.clock.now() == 0.0
        # Its first heartbeat, after 100 ms of unit time.
        msg = bus.recv(timeout=1.0)
        assert msg is not None and msg.arbitration_id == heartbeat
        assert msg.timestamp == pytest.approx(0.1) and bus.clock.now() == pytest.approx(0.1)
    finally:
        bus.shutdown()


def test_recv_timeout_steps_the_unit_exactly() -> None:
    bus = SilBus(seed=2, can_filters=[{"can_id": 0x7FF, "can_mask": 0x7FF}])
    try:
        assert bus.recv(timeout=0.25) is None  # nothing passes the filter
        assert bus.unit.ticks == 250
        assert bus.recv(timeout=0) is None and bus.unit.ticks == 250
    finally:
        bus.shutdown()


@pytest.mark.parametrize(
    "msg",
    [
        can.Message(arbitration_id=0x101, is_extended_id=True, data=b"\x00"),
        can.Message(arbitration_id=0x101, is_extended_id=False, is_remote_frame=True),
    ],
)
def test_only_standard_data_frames_go_on(msg: can.Message) -> None:
    bus = SilBus(seed=2)
    try:
        with pytest.raises(can.CanOperationError):
            bus.send(msg)
        assert bus.unit.rx_stats()["frames"] == 0
    finally:
        bus.shutdown()


def test_bad_bus_argument_is_one_clear_error() -> None:
    with pytest.raises(ValueError, match="'maybe' is not a flag"):
        SilBus(backlash="maybe")


def traffic(seed: int) -> list[tuple[float, int, bytes]]:
    rig = Rig(seed=seed)
    rig.home()
    with operations.enabled(rig.sup):
        for _ in range(25):
            rig.group([1.5, 0.0, 1.5], [0.0] * 3, 0.5)
    rig.close()
    assert rig.bus.log is not None
    return [(m.timestamp, m.arbitration_id, bytes(m.data)) for m in rig.bus.log]


def test_a_supervised_run_is_deterministic() -> None:
    first, second = traffic(4), traffic(4)
    assert len(first) > 1000 and first == second


def test_supervisor_waits_are_unit_time() -> None:
    bus = SilBus(seed=2)
    sup = Supervisor(bus, session_id=7).start()
    try:
        assert sup.clock is bus.clock
        sup.wait_for_unit(1.0)
        assert sup.status.state == NodeState.PREOP and bus.unit.ticks == 100
        assert not sup.wait_for(lambda: False, 0.5)
        assert bus.unit.ticks == 600
        # Heartbeats went out at 10 Hz meanwhile, from t = 0: 0, 0.1 .. 0.6 s;
        # the last after the 600th tick, so the unit takes it in the next.
        assert bus.unit.rx_stats()["accepted"] == 6
        bus.step(1)
        assert bus.unit.rx_stats()["accepted"] == 7
    finally:
        sup.close()
        bus.shutdown()


def test_missing_library_is_a_bus_that_cannot_open(monkeypatch, tmp_path) -> None:
    from turbot import sil

    monkeypatch.setattr(sil, "_lib", None)
    monkeypatch.setenv("TURBOT_SIL_LIB", str(tmp_path / "libturbot_sil.so"))
    with pytest.raises(can.CanInitializationError, match="does not exist: build it"):
        can.Bus(interface="turbot-sil")
