"""A raw command-frame driver for the lockstep SIL unit, for tests.

The host stack (``turbot.supervisor`` over ``turbot.sil_bus``) sends only
what the unit's rules allow; the safety property tests need a rogue-capable
host instead (any command in any state and order, counters of their own).
This is that host: every DBC command message encoded with its E2E counter
(one per message; a configuration group shares one across its four frames)
and CRC by ``turbot.protocol.Codec``, injected straight into the unit.

The counters live here, not in the unit: ``counters()``/``set_counters()``
let a snapshot of the unit be restored together with the host's state.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from turbot import sil
from turbot.protocol import Codec

CONFIG_GROUP = ("CONFIG_SETPOINT_SEG1", "CONFIG_SETPOINT_SEG2", "CONFIG_SETPOINT_SEG3")


class FrameDriver:
    """Encodes and injects command frames into one SilUnit."""

    def __init__(self, unit: sil.SilUnit) -> None:
        self.unit = unit
        self.codec = Codec(unit.node_id)
        self._counters: dict[str, int] = {}

    def counters(self) -> dict[str, int]:
        return dict(self._counters)

    def set_counters(self, counters: dict[str, int]) -> None:
        self._counters = dict(counters)

    def next_counter(self, key: str) -> int:
        value = (self._counters.get(key, -1) + 1) & 0xFF
        self._counters[key] = value
        return value

    def encode(self, name: str, counter: int | None = None, **signals: Any) -> tuple[int, bytes]:
        """One message; E2E messages get the next counter of their own unless given."""
        message = self.codec.message(name)
        protected = {"crc", "counter"} <= {s.name for s in message.signals}
        if protected and counter is None:
            counter = self.next_counter(name)
        return self.codec.encode(name, signals, counter=counter if protected else None)

    def send(self, name: str, counter: int | None = None, **signals: Any) -> tuple[int, bytes]:
        """Encode and inject one message; returns (id, data)."""
        frame_id, data = self.encode(name, counter, **signals)
        self._inject(frame_id, data)
        return frame_id, data

    def send_group(
        self,
        theta_rad: Sequence[float],
        delta_rad: Sequence[float],
        q_ins_mm: float,
        *,
        period_ms: float = 0.0,
        counter: int | None = None,
    ) -> int:
        """One configuration group (SEG1..SEG3 then INS, one counter); returns it."""
        c = self.next_counter("CONFIG_GROUP") if counter is None else counter
        for s, name in enumerate(CONFIG_GROUP):
            self.send(name, counter=c, theta_rad=theta_rad[s], delta_rad=delta_rad[s])
        self.send("CONFIG_SETPOINT_INS", counter=c, q_ins_mm=q_ins_mm, period_ms=period_ms)
        return c

    def estop(self, *, broadcast: bool = True, data: bytes = b"\x00") -> None:
        """The e-stop frame (id 0, or the node's own id)."""
        self._inject(0 if broadcast else self.unit.node_id, data)

    def _inject(self, frame_id: int, data: bytes) -> None:
        if not self.unit.inject(frame_id, data):
            raise RuntimeError("the unit's RX queue is full")
