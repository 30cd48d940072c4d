"""The lockstep SIL as a python-can bus: the firmware core on its plant, one unit.

``can.Bus(interface="turbot-sil")`` (registered through the ``can.interface``
entry point) opens a bus with one simulated unit on it. Frames sent on the bus
go into the unit's CAN receive queue exactly as from a wire; the frames the
unit sends come back from ``recv()``. Time is the unit's: nothing happens
between two calls, and the bus's :class:`LockstepClock` advances the firmware
in 1 ms ticks when it is slept on. A :class:`turbot.supervisor.Supervisor`
opened on this bus takes that clock, so all of its waiting (commands,
heartbeats, homing, streaming) steps the firmware, deterministically, in the
caller's thread.

``bus.unit`` is the low-level :class:`turbot.sil.SilUnit` (faults to inject,
parameters, the plant's truth); ``bus.tracker()`` is the plant's true
configuration as a calibration tracker (the seed's magnetic tracker).

Bus arguments (``--bus-arg KEY=VALUE`` on the command line): ``seed``,
``node_id``, ``elasticity_scale``, ``backlash``, ``friction`` (0/1), and
``chunk_ms``, the most the clock steps between two services of its listeners.
"""

from __future__ import annotations

import collections
import contextlib
import math
from collections.abc import Callable, Iterable, Iterator
from typing import Any

import can

from turbot import sil
from turbot.supervisor import Supervisor

TICK_S = sil.TICK_S


def _flag(value: Any) -> bool:
    if isinstance(value, str):
        if value.lower() not in ("0", "1", "true", "false"):
            raise ValueError(f"{value!r} is not a flag (0, 1, true, false)")
        return value.lower() in ("1", "true")
    return bool(value)


class LockstepClock:
    """The unit's clock: ``now()`` is its tick count in seconds; ``sleep(s)``
    steps to the first tick at or after now + s, calling every attached
    listener after each step of at most ``chunk`` ticks."""

    def __init__(self, bus: SilBus, chunk: int) -> None:
        self._bus = bus
        self.chunk = chunk
        self._listeners: list[Callable[[], None]] = []

    def now(self) -> float:
        return self._bus.unit.ticks * TICK_S

    def sleep(self, seconds: float) -> None:
        # To the first tick at or after now + seconds (a nanosecond of float
        # rounding is not a tick).
        self.advance(math.ceil(seconds / TICK_S - 1e-6))

    def advance(self, ticks: int) -> None:
        left = ticks
        while left > 0:
            n = min(self.chunk, left)
            self._bus.step(n)
            left -= n
            for listener in tuple(self._listeners):
                listener()

    def attach(self, listener: Callable[[], None]) -> Callable[[], None]:
        """Call `listener()` after every step; returns the function that detaches it."""
        self._listeners.append(listener)

        def detach() -> None:
            if listener in self._listeners:
                self._listeners.remove(listener)

        return detach


class SilBus(can.BusABC):
    """One lockstep SIL unit behind the python-can bus interface."""

    def __init__(
        self,
        channel: Any = "turbot-sil",
        can_filters: can.typechecking.CanFilters | None = None,
        *,
        seed: int = 1,
        node_id: int = 1,
        elasticity_scale: float = 1.0,
        backlash: Any = True,
        friction: Any = True,
        initial_backbone_mm: Iterable[float] | None = None,
        chunk_ms: int = 5,
        **kwargs: Any,
    ) -> None:
        if int(chunk_ms) < 1:
            raise ValueError(f"chunk_ms {chunk_ms} must be at least 1")
        try:
            sil.load_library()
        except sil.SilLibraryMissingError as exc:
            raise can.CanInitializationError(str(exc)) from None
        self.unit = sil.SilUnit(
            seed=int(seed),
            node_id=int(node_id),
            elasticity_scale=float(elasticity_scale),
            backlash=_flag(backlash),
            friction=_flag(friction),
            initial_backbone_mm=initial_backbone_mm,
        )
        self.clock = LockstepClock(self, int(chunk_ms))
        self.channel_info = f"turbot-sil lockstep unit (node {int(node_id)}, seed {int(seed)})"
        # Frames the unit sent and nobody has received yet, oldest first.
        self._rx: collections.deque[can.Message] = collections.deque()
        # Every frame on the bus, both ways, when a test wants the exact traffic.
        self.log: list[can.Message] | None = None
        super().__init__(channel=channel, can_filters=can_filters, **kwargs)

    # --- time ------------------------------------------------------------------
    def step(self, ticks: int) -> None:
        """Advance the unit `ticks` ticks and collect what it sent (no listeners:
        use ``clock.sleep`` or ``clock.advance`` to let a supervisor run)."""
        self.unit.advance(ticks)
        now = self.unit.ticks * TICK_S
        for frame_id, data in self.unit.take_sent():
            msg = can.Message(
                timestamp=now,
                arbitration_id=frame_id,
                data=data,
                is_extended_id=False,
                is_rx=True,
                channel=self.channel_info,
            )
            self._rx.append(msg)
            if self.log is not None:
                self.log.append(msg)

    # --- python-can ------------------------------------------------------------
    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        if msg.is_extended_id or msg.is_remote_frame or msg.is_error_frame or msg.is_fd:
            raise can.CanOperationError(
                "the unit's controller takes standard data frames only (11-bit id, 0-8 bytes)"
            )
        data = bytes(msg.data)
        if not self.unit.inject(msg.arbitration_id, data):
            raise can.CanOperationError("the unit's CAN receive queue is full")
        if self.log is not None:
            self.log.append(
                can.Message(
                    timestamp=self.clock.now(),
                    arbitration_id=msg.arbitration_id,
                    data=data,
                    is_extended_id=False,
                    is_rx=False,
                )
            )

    def recv(self, timeout: float | None = None) -> can.Message | None:
        """The next frame the unit sent; waiting steps the unit (lockstep time,
        1 ms ticks): up to `timeout` seconds of it, or until a frame comes."""
        end = None if timeout is None else self.clock.now() + timeout
        while True:
            while self._rx:
                msg = self._rx.popleft()
                if self._matches_filters(msg):
                    return msg
            if end is not None and self.clock.now() >= end - 0.5 * TICK_S:
                return None
            self.clock.advance(1)

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        msg = self.recv(timeout)
        return msg, True

    def shutdown(self) -> None:
        self._rx.clear()
        super().shutdown()

    @staticmethod
    def _detect_available_configs() -> list[dict[str, Any]]:
        return [{"interface": "turbot-sil", "channel": "turbot-sil"}]

    def frames(self, name: str | None = None, since: int = 0) -> list[dict[str, Any]]:
        """Decoded signals of the frames the unit sent (one message, or all)
        from index `since` of the log on (``len(bus.log)`` marks a point)."""
        if self.log is None:
            raise RuntimeError("the bus keeps no log: set bus.log = [] first")
        out = []
        for msg in self.log[since:]:
            if msg.is_rx:
                d = self.unit.codec.decode(msg.arbitration_id, bytes(msg.data), check_e2e=False)
                if name is None or d.name == name:
                    out.append(dict(d.signals))
        return out

    # --- truth -----------------------------------------------------------------
    def tracker(self):
        """The plant's true configuration as a calibration tracker (noise-free)."""
        from turbot.calibration.tracker import SilTracker

        return SilTracker(self.unit)


@contextlib.contextmanager
def supervised(session_id: int = 1, **bus_args: Any) -> Iterator[tuple[Supervisor, SilBus]]:
    """A started Supervisor on a new SIL bus (its unit heard once), closed after."""
    bus = SilBus(**bus_args)
    sup = Supervisor(bus, session_id=session_id).start()
    try:
        sup.wait_for_unit(1.0)
        yield sup, bus
    finally:
        sup.close()
        bus.shutdown()
