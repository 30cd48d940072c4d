"""The supervisor's injectable clock: on a stepped clock it runs no threads,
services the bus after every step and keeps its deadlines in that clock's time."""

from __future__ import annotations

import uuid

import can
import pytest
from turbot.protocol import Codec, function_of
from turbot.supervisor import NoUnit, SetpointStreamer, SteppedClock, Supervisor, SystemClock


class StepClock:
    """Time in 1 ms steps, advanced only by sleep(); listeners after each step."""

    def __init__(self) -> None:
        self.t_ms = 0
        self.listeners: list = []

    def now(self) -> float:
        return self.t_ms * 1e-3

    def sleep(self, seconds: float) -> None:
        for _ in range(round(seconds * 1e3)):
            self.t_ms += 1
            for f in list(self.listeners):
                f()

    def attach(self, listener):
        self.listeners.append(listener)
        return lambda: self.listeners.remove(listener)


@pytest.fixture()
def buses():
    channel = f"clock-{uuid.uuid4().hex[:8]}"
    host = can.Bus(interface="virtual", channel=channel)
    wire = can.Bus(interface="virtual", channel=channel)
    yield host, wire
    host.shutdown()
    wire.shutdown()


def drain(bus: can.BusABC) -> list[can.Message]:
    out = []
    while (m := bus.recv(timeout=0)) is not None:
        out.append(m)
    return out


def test_clock_kinds() -> None:
    assert isinstance(StepClock(), SteppedClock)
    assert not isinstance(SystemClock(), SteppedClock)


def test_stepped_supervisor_heartbeats_and_streams_on_its_clock(buses) -> None:
    host, wire = buses
    clock = StepClock()
    sup = Supervisor(host, session_id=3, clock=clock).start()
    try:
        assert sup._threads == []  # nothing runs behind the caller's back
        streamer = SetpointStreamer(sup, rate_hz=250.0)
        stats = streamer.run(lambda t: [1.5, 0.0, 1.5, 0.0, 1.5, 0.0, 2.0], duration_s=0.1)
        # 0, 4, ..., 100 ms: 26 groups, each exactly on its deadline.
        assert stats.sent == 26 and stats.missed_deadlines == 0
        assert stats.lateness_s == [0.0] * 26
        assert streamer.sent_t == pytest.approx([k * 0.004 for k in range(26)])
        assert clock.now() == pytest.approx(0.104)  # the deadline it stopped at
        frames = drain(wire)
        codec = Codec()
        heartbeat = function_of(codec.message("HOST_HEARTBEAT").frame_id)
        beats = [m for m in frames if function_of(m.arbitration_id) == heartbeat]
        assert len(beats) == 2  # at 0 and 100 ms, 10 Hz
        assert len(frames) == 26 * 4 + 2
        # A command nobody answers times out in the clock's time, not the wall's.
        with pytest.raises(NoUnit):
            sup.node_control("START", timeout_s=0.5)
        assert clock.now() == pytest.approx(0.604)
    finally:
        sup.close()
    assert clock.listeners == []
