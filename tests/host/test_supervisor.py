"""Supervisor logic over python-can's virtual bus against a scripted responder.

These check the host side alone (acknowledgement matching, refusals in words,
timeouts, streaming groups); the end-to-end tests against the real firmware
are in tests/hil and tests/cli.
"""

from __future__ import annotations

import itertools
import time

import can
import pytest
from scripted_unit import ScriptedUnit
from turbot.protocol import Codec, e2e, function_of
from turbot.supervisor import NodeState, NoUnit, Refused, SetpointStreamer, Supervisor

_channels = itertools.count()


class Responder(ScriptedUnit):
    """Answers like a unit: heartbeat, COMMAND_RESULT, PARAM_RESPONSE."""

    def __init__(self, channel: str, refuse: dict[str, int] | None = None, silent=False):
        super().__init__(channel)
        self.refuse = refuse or {}
        self.silent = silent
        self.received: list[can.Message] = []
        self.start()

    def answer(self, msg, name, signals):
        self.received.append(msg)
        if name == "PARAM_REQUEST":
            self.send(
                "PARAM_RESPONSE",
                {
                    "op": signals["op"],
                    "param_id": signals["param_id"],
                    "counter": signals["counter"],
                    "result": 0,
                    "value": signals["value"] + 1.0,
                },
            )
        elif name in ("NODE_CONTROL", "JOINT_SETPOINT", "HOMING_COMMAND"):
            code = self.refuse.get(name, 0)
            self.send(
                "COMMAND_RESULT",
                {
                    "command_id": function_of(msg.arbitration_id),
                    "counter": signals["counter"],
                    "result": code,
                    "detail": 2 if code else 255,
                    "state": 3,
                },
            )


@pytest.fixture
def pair(request):
    channel = f"sup{next(_channels)}"
    kwargs = getattr(request, "param", {})
    unit = Responder(channel, **kwargs)
    sup = Supervisor(can.Bus(interface="virtual", channel=channel), heartbeat_hz=20).start()
    yield sup, unit
    sup.close()
    sup.bus.shutdown()
    unit.close()


def test_node_state_matches_the_dbc():
    assert {s.value: s.name for s in NodeState} == Codec().choices("UNIT_HEARTBEAT", "state")


def test_discovery_state_and_acknowledged_command(pair):
    sup, unit = pair
    status = sup.wait_for_unit(1.0)
    assert status.state is NodeState.READY and status.homed_mask == 1023
    assert 1 in sup.nodes_seen
    result = sup.node_control("START")
    assert result["result"] == 0
    # host heartbeat reaches the unit with the session id and valid E2E
    assert sup.wait_for(lambda: any(m.arbitration_id == 0x3C1 for m in unit.received), 1.0)
    hb = next(m for m in unit.received if m.arbitration_id == 0x3C1)
    assert e2e.check(hb.arbitration_id, bytes(hb.data))
    assert Codec().decode(0x3C1, bytes(hb.data)).signals["session_id"] == sup.session_id


@pytest.mark.parametrize("pair", [{"refuse": {"JOINT_SETPOINT": 7}}], indirect=True)
def test_refusal_carries_the_code_in_words(pair):
    sup, _ = pair
    sup.wait_for_unit(1.0)
    with pytest.raises(Refused) as info:
        sup.command(
            "JOINT_SETPOINT",
            {"joint_index": 2, "target_mm": 1.0, "speed_limit_mm_s": 1.0},
            what="jog joint 2",
        )
    assert info.value.error_code == 7 and info.value.name == "NOT_HOMED"
    assert "jog joint 2 refused: NOT_HOMED (7): the joint is not homed" in str(info.value)


@pytest.mark.parametrize("pair", [{"silent": True}], indirect=True)
def test_silent_unit_is_reported(pair):
    sup, _ = pair
    with pytest.raises(NoUnit, match="no heartbeat from unit 1"):
        sup.wait_for_unit(0.2)
    with pytest.raises(NoUnit, match="no answer"):
        sup.node_control("START", timeout_s=0.1)


def test_parameter_round_trip(pair):
    sup, _ = pair
    sup.wait_for_unit(1.0)
    assert sup.param("WRITE", 0x001, 40.0) == pytest.approx(41.0)


def test_stream_groups_are_four_frames_with_one_counter(pair):
    sup, unit = pair
    sup.wait_for_unit(1.0)
    streamer = SetpointStreamer(sup, rate_hz=200)
    psi = [1.2, 0.3, 1.5707963, -3.5, 1.0, 3.0, -5.0]  # delta wraps into [-pi, pi]
    streamer.run(lambda t: psi, duration_s=0.1)
    assert streamer.stats.sent >= 15
    time.sleep(0.1)
    frames = [m for m in unit.received if 3 <= function_of(m.arbitration_id) <= 6]
    codec = Codec()
    groups: dict[int, list[str]] = {}
    for m in frames:
        d = codec.decode(m.arbitration_id, bytes(m.data))  # checks the E2E crc
        groups.setdefault(d.signals["counter"], []).append(d.name)
    complete = [g for g in groups.values() if len(g) == 4]
    assert len(complete) >= 15
    assert all(
        g
        == [
            "CONFIG_SETPOINT_SEG1",
            "CONFIG_SETPOINT_SEG2",
            "CONFIG_SETPOINT_SEG3",
            "CONFIG_SETPOINT_INS",
        ]
        for g in complete
    )
    last = codec.decode(frames[1].arbitration_id, bytes(frames[1].data)).signals
    assert last["delta_rad"] == pytest.approx(-3.5 + 2 * 3.141592653589793, abs=1e-6)
