"""The supervisor's check of what a unit was built from, against a scripted
unit on python-can's virtual bus: match, mismatch (in hex, which digest),
firmware without identity parameters, silence, one read per session, and the
PARAM_REQUEST counter resync a passive monitor needs."""

from __future__ import annotations

import itertools
import time

import can
import pytest
from scripted_unit import ScriptedUnit
from turbot.exitcodes import ExitCode
from turbot.profile import identity
from turbot.protocol import Codec, function_of
from turbot.supervisor import NoUnit, ProfileMismatch, Supervisor, UnitIdentity

_channels = itertools.count()
HOST = UnitIdentity.host()
IDS = {p.id: p.name for p in identity()}
CODES = {v: k for k, v in Codec().choices("COMMAND_RESULT", "result").items()}


class IdentityUnit(ScriptedUnit):
    """Heartbeats READY and answers PARAM_REQUEST READs of the identity ids.

    ``values`` overrides the host's values by name; a name in ``unknown`` is
    answered PARAM_UNKNOWN; ``silent_params`` never answers a request. With
    ``last_counter`` set, the unit judges the alive counter like the firmware
    (core/e2e.cpp check_counter) from that state, so out-of-sequence requests
    get STALE_COUNTER / DUPLICATE_COUNTER in a COMMAND_RESULT.
    """

    def __init__(
        self,
        channel: str,
        values: dict[str, int] | None = None,
        unknown: tuple[str, ...] = (),
        silent_params: bool = False,
        last_counter: int | None = None,
    ) -> None:
        super().__init__(channel)
        self.values = {**HOST, **(values or {})}
        self.unknown = unknown
        self.silent_params = silent_params
        self.synced = last_counter is not None
        self.last = last_counter or 0
        self.reads: list[int] = []
        self.refused: list[str] = []
        self.start()

    def judge(self, counter: int) -> str:
        if not self.synced:
            self.synced, self.last = True, counter
            return "OK"
        delta = (counter - self.last) & 0xFF
        if delta == 0:
            return "DUPLICATE_COUNTER"
        if delta >= 128:
            return "STALE_COUNTER"
        self.last = counter
        return "OK" if delta <= 15 else "STALE_COUNTER"  # a jump: refused, resynced

    def answer(self, msg: can.Message, name: str, signals: dict) -> None:
        if self.silent_params or name != "PARAM_REQUEST":
            return
        counter = int(signals["counter"])
        verdict = self.judge(counter)
        if verdict != "OK":
            self.refused.append(verdict)
            self.send(
                "COMMAND_RESULT",
                {
                    "command_id": function_of(msg.arbitration_id),
                    "counter": counter,
                    "result": CODES[verdict],
                    "detail": 255,
                    "state": 3,
                },
            )
            return
        pid = int(signals["param_id"])
        self.reads.append(pid)
        entry = IDS.get(pid)
        known = entry is not None and entry not in self.unknown
        self.send(
            "PARAM_RESPONSE",
            {
                "op": signals["op"],
                "param_id": pid,
                "counter": counter,
                "result": 0 if known else CODES["PARAM_UNKNOWN"],
                "value": float(self.values[entry]) if known else 0.0,
            },
        )


@pytest.fixture
def pair(request):
    channel = f"ident{next(_channels)}"
    unit = IdentityUnit(channel, **getattr(request, "param", {}))
    sup = Supervisor(can.Bus(interface="virtual", channel=channel), heartbeat_hz=0).start()
    sup.wait_for_unit(1.0)
    yield sup, unit
    sup.close()
    sup.bus.shutdown()
    unit.close()


def test_matching_unit_passes_and_is_read_once(pair):
    sup, unit = pair
    ident = sup.check_identity()
    assert ident.matches() and ident.values == HOST
    assert ident.firmware_version() is not None
    assert sorted(unit.reads) == sorted(IDS)
    sup.check_identity()
    sup.identity()
    assert len(unit.reads) == len(IDS)  # cached: one read per session
    # A restart of the unit (it may have been reflashed) reads again.
    sup.status.restarts.append(time.monotonic())
    sup.check_identity()
    assert len(unit.reads) == 2 * len(IDS)


@pytest.mark.parametrize("pair", [{"values": {"profile_digest": 0x123456}}], indirect=True)
def test_other_profile_is_refused_in_hex(pair):
    sup, _ = pair
    with pytest.raises(ProfileMismatch) as info:
        sup.check_identity()
    message = str(info.value)
    assert info.value.code == ExitCode.PROFILE_MISMATCH
    assert "another actuation profile" in message
    assert (
        f"profile_digest is 0x123456 on the unit, 0x{HOST['profile_digest']:06X} on this host"
        in message
    )
    assert f"0x{HOST['profile_digest']:06X} on this host (protocol/turbot_profile.toml)" in message
    assert "param_table_digest" not in message and "\n" not in message
    assert "Not moving" in message


@pytest.mark.parametrize(
    "pair",
    [{"values": {"param_table_digest": 0xABCDEF, "firmware_version": 99999}}],
    indirect=True,
)
def test_other_parameter_table_is_refused(pair):
    sup, _ = pair
    with pytest.raises(ProfileMismatch, match="param_table_digest is 0xABCDEF on the unit") as info:
        sup.check_identity()
    assert "profile_digest" not in str(info.value).replace("param_table_digest", "")
    # The firmware version alone is not a reason to refuse; it is reported.
    assert sup.identity().firmware_version() == "9.99.99"


@pytest.mark.parametrize("pair", [{"values": {"firmware_version": 99999}}], indirect=True)
def test_another_firmware_version_built_from_this_profile_may_move(pair):
    sup, _ = pair
    assert sup.check_identity().firmware_version() == "9.99.99"


@pytest.mark.parametrize(
    "pair",
    [{"unknown": ("firmware_version", "profile_digest", "param_table_digest")}],
    indirect=True,
)
def test_firmware_without_identity_parameters_is_refused_clearly(pair):
    sup, _ = pair
    ident = sup.identity()
    assert ident.values == {} and not ident.matches()
    with pytest.raises(ProfileMismatch, match="predates the identity parameters"):
        sup.check_identity()


@pytest.mark.parametrize("pair", [{"silent_params": True}], indirect=True)
def test_unit_that_does_not_answer_the_read(pair):
    sup, _ = pair
    with pytest.raises(NoUnit, match="did not answer the read of firmware_version"):
        sup.check_identity(timeout_s=0.1)


@pytest.mark.parametrize("last", [0, 1, 15, 16, 100, 127, 128, 129, 200, 254, 255])
def test_passive_reads_resync_the_counter(last):
    """A supervisor that never heartbeated (a monitor) starts its counter at 0,
    whatever the unit last accepted from another host: every case resyncs."""
    channel = f"ident{next(_channels)}"
    unit = IdentityUnit(channel, last_counter=last)
    sup = Supervisor(can.Bus(interface="virtual", channel=channel), heartbeat_hz=0).start()
    try:
        sup.wait_for_unit(1.0)
        assert sup.identity().values == HOST
        assert len(unit.refused) <= 3, unit.refused
    finally:
        sup.close()
        sup.bus.shutdown()
        unit.close()


def test_without_resync_an_out_of_sequence_read_is_refused():
    channel = f"ident{next(_channels)}"
    unit = IdentityUnit(channel, last_counter=200)
    sup = Supervisor(can.Bus(interface="virtual", channel=channel), heartbeat_hz=0).start()
    try:
        sup.wait_for_unit(1.0)
        with pytest.raises(Exception, match="STALE_COUNTER"):
            sup.param("READ", identity()[0].id)
    finally:
        sup.close()
        sup.bus.shutdown()
        unit.close()
