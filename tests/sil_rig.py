"""The lockstep tests' rig: the shipped host (Supervisor, operations) over the
SIL bus, and the bus's record of every frame for the exact-traffic checks.

Importing it skips the calling module when the SIL library is not built.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import pytest
from turbot import operations, sil
from turbot.supervisor import SetpointStreamer, Supervisor

try:
    sil.load_library()
except sil.SilLibraryMissingError as exc:
    pytest.skip(f"SIL library not built: {exc}", allow_module_level=True)

from turbot.sil_bus import SilBus

HALF_PI = math.pi / 2


class Rig:
    """A Supervisor on a SilBus (one unit); ``unit`` is its low-level core."""

    def __init__(
        self, *, session_id: int = 1, heartbeat_hz: float = 10.0, log: bool = True, **bus_args: Any
    ):
        self.bus = SilBus(**bus_args)
        self.bus.log = [] if log else None
        self.unit = self.bus.unit
        self.clock = self.bus.clock
        self.sup = Supervisor(self.bus, session_id=session_id, heartbeat_hz=heartbeat_hz).start()
        self.streamer = SetpointStreamer(self.sup, rate_hz=250.0)

    def close(self) -> None:
        self.sup.close()
        self.bus.shutdown()

    # --- time ---
    def ms(self, ticks: int) -> None:
        """Let `ticks` ms pass (the supervisor receives and heartbeats meanwhile)."""
        self.clock.advance(ticks)

    # --- operations, as the CLI runs them ---
    def home(self) -> None:
        self.sup.wait_for_unit(1.0)
        operations.home_all(self.sup, timeout_s=8.0)

    def enable(self) -> None:
        operations.enable(self.sup)

    def group(
        self, theta: Sequence[float], delta: Sequence[float], q_ins: float, ms: int = 4
    ) -> int:
        """One configuration group (the streamer's encoding), then `ms` ms."""
        c = self.streamer.send_group(
            [theta[0], delta[0], theta[1], delta[1], theta[2], delta[2], q_ins]
        )
        self.ms(ms)
        return c

    def straight(self, q_ins: float, groups: int) -> None:
        for _ in range(groups):
            self.group([HALF_PI] * 3, [0.0] * 3, q_ins)

    # --- the exact traffic ---
    def mark(self) -> int:
        assert self.bus.log is not None
        return len(self.bus.log)

    def received(self, name: str | None = None, since: int = 0) -> list[dict[str, Any]]:
        """Signals of the unit's frames (by message name) since a mark."""
        return self.bus.frames(name, since)

    def results(self, since: int = 0) -> list[dict[str, Any]]:
        return self.received("COMMAND_RESULT", since)

    def code(self, name: str) -> int:
        return self.unit.code(name)


@pytest.fixture()
def rig_factory():
    rigs: list[Rig] = []

    def make(**kwargs: Any) -> Rig:
        rigs.append(Rig(**kwargs))
        return rigs[-1]

    yield make
    for r in rigs:
        r.close()
