"""The "unit port": the few things calibration asks of a unit, over its CAN protocol.

Two backends share one algorithm code path:

- :class:`SilPort`: the firmware core on the plant model in lockstep
  (:class:`turbot.sil.SilUnit`). Frames go through the unit's CAN receive path
  exactly as on a bus; time advances only when the port streams, so runs are
  fast and deterministic (the tests and the benchmark).
- :class:`SupervisorPort`: a live unit on any python-can bus through
  :class:`turbot.supervisor.Supervisor`, setpoints streamed in real time on
  absolute deadlines (:class:`turbot.supervisor.SetpointStreamer`).

Everything that can go wrong on the unit's side is raised as the
supervisor's errors (:class:`~turbot.supervisor.Refused` with the unit's code
in words, :class:`~turbot.supervisor.UnitFault`, :class:`~turbot.supervisor.NoUnit`),
so the CLI reports them like every other command.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from typing import Protocol

import numpy as np

from turbot.errors import describe
from turbot.profile import JOINT_COUNT, param_by_name
from turbot.supervisor import NodeState, NoUnit, Refused, SetpointStreamer, Supervisor, UnitFault

STREAM_PERIOD_S = 0.004  # 250 Hz, the profile's default host stream rate

# Called after every streamed period with the period's index; returning True
# ends the stream early.
PeriodHook = Callable[[int], bool | None]


class UnitPort(Protocol):
    period_s: float

    def now_s(self) -> float: ...
    def state(self) -> str: ...
    def read_param(self, name: str) -> float: ...
    def write_param(self, name: str, value: float) -> float: ...
    def save_params(self) -> None: ...
    def ensure_ready(self) -> None: ...
    def ensure_enabled(self) -> None: ...
    def wait(self, seconds: float) -> None: ...
    def joint_positions_mm(self) -> np.ndarray: ...
    def stream(self, setpoints: Sequence[np.ndarray], hook: PeriodHook | None = None) -> int: ...


def _check_psi(psi: np.ndarray) -> list[float]:
    values = [float(v) for v in psi]
    if len(values) != 7 or not all(math.isfinite(v) for v in values):
        raise ValueError(f"a configuration setpoint is 7 finite numbers, got {values}")
    return values


# ------------------------------------------------------------------ SIL ----


class SilPort:
    """A lockstep SIL unit; all traffic is CAN frames through the unit's RX path."""

    def __init__(self, unit, period_s: float = STREAM_PERIOD_S) -> None:  # turbot.sil.SilUnit
        self.unit = unit
        self.period_s = period_s
        self._ticks = max(1, round(period_s / 1e-3))

    def now_s(self) -> float:
        return self.unit.time_s

    def state(self) -> str:
        return self.unit.state

    def _raise_if_faulted(self) -> None:
        if self.unit.state in ("FAULT", "ESTOP"):
            words = [
                f"{describe(c)} [{'unit' if j == 255 else f'joint {j}'}]"
                for c, j in self.unit.faults()
            ]
            raise UnitFault(f"the unit faulted: {'; '.join(words) or self.unit.state}")

    def _param(self, op: str, name: str, value: float = 0.0) -> float:
        pid = param_by_name(name).id if name else 0
        ops = {v: k for k, v in self.unit.codec.choices("PARAM_REQUEST", "op").items()}
        self.unit.recv("PARAM_RESPONSE")
        self.unit.send("PARAM_REQUEST", op=ops[op], param_id=pid, value=value)
        counter = self.unit.counters["PARAM_REQUEST"]
        for _ in range(20):
            self.unit.step(1)
            for f in self.unit.recv("PARAM_RESPONSE"):
                if int(f.signals["counter"]) != counter:
                    continue
                code = int(f.signals["result"])
                if code != 0:
                    raise Refused(f"parameter {op} {name or ''}".strip(), code)
                return float(f.signals["value"])
        raise NoUnit(f"parameter {op} {name}: no answer from the unit")

    def read_param(self, name: str) -> float:
        return self._param("READ", name)

    def write_param(self, name: str, value: float) -> float:
        return self._param("WRITE", name, value)

    def save_params(self) -> None:
        self._param("SAVE", "")

    def _node(self, command: str, want: str, steps: int = 60) -> None:
        self.unit.results()
        self.unit.node_control(command)
        for _ in range(steps):
            self.unit.step(1)
            if self.unit.state == want:
                return
        for r in self.unit.results():
            if int(r["result"]) != 0:
                raise Refused(command, int(r["result"]))
        self._raise_if_faulted()
        raise UnitFault(f"{command}: the unit is {self.unit.state}, expected {want}")

    def ensure_ready(self) -> None:
        self._raise_if_faulted()
        if self.unit.state == "READY":
            return
        if self.unit.state != "ENABLED":
            raise UnitFault(f"the unit is {self.unit.state}: home it first (READY needed)")
        self._node("STOP", "READY", steps=2000)

    def ensure_enabled(self) -> None:
        self._raise_if_faulted()
        if self.unit.state == "ENABLED":
            return
        if self.unit.state != "READY":
            raise UnitFault(f"the unit is {self.unit.state}: home it first (READY needed)")
        if self.unit.heartbeat_period_ticks == 0:
            self.unit.heartbeat_period_ticks = 100
            self.unit.heartbeat()
        self._node("START", "ENABLED")

    def wait(self, seconds: float) -> None:
        """Let time pass without streaming (READY: the unit holds by itself)."""
        self.unit.step(max(1, round(seconds / 1e-3)))
        self._raise_if_faulted()

    def joint_positions_mm(self) -> np.ndarray:
        # What JOINT_STATUS reports (the homed encoder); read directly so a
        # sample is not up to a 10 ms round-robin old.
        return np.array([self.unit.measured_mm(j) for j in range(JOINT_COUNT)])

    def stream(self, setpoints: Sequence[np.ndarray], hook: PeriodHook | None = None) -> int:
        period_ms = self._ticks * 1.0
        sent = 0
        for k, psi in enumerate(setpoints):
            values = _check_psi(psi)
            self.unit.send_group(values[0:6:2], values[1:6:2], values[6], period_ms=period_ms)
            self.unit.step(self._ticks, chunk=self._ticks)
            sent += 1
            # Take every frame (telemetry too): the SIL keeps what is not taken.
            for f in self.unit.recv():
                if f.name == "COMMAND_RESULT" and int(f.signals["result"]) != 0:
                    raise Refused(
                        "configuration setpoint", int(f.signals["result"]), int(f.signals["detail"])
                    )
            self._raise_if_faulted()
            if hook is not None and hook(k):
                break
        return sent


# ----------------------------------------------------------------- live ----


class SupervisorPort:
    """A live unit through the supervisor; streaming runs in real time."""

    def __init__(self, sup: Supervisor, period_s: float = STREAM_PERIOD_S) -> None:
        self.sup = sup
        self.period_s = period_s

    def now_s(self) -> float:
        return time.monotonic()

    def state(self) -> str:
        return self.sup.state_name()

    def _raise_if_faulted(self) -> None:
        if self.sup.status.state in (NodeState.FAULT, NodeState.ESTOP):
            active = [f.words() for f in self.sup.faults if f.active]
            raise UnitFault(f"the unit faulted: {'; '.join(active) or self.sup.state_name()}")

    def read_param(self, name: str) -> float:
        return self.sup.param("READ", param_by_name(name).id)

    def write_param(self, name: str, value: float) -> float:
        return self.sup.param("WRITE", param_by_name(name).id, value)

    def save_params(self) -> None:
        self.sup.param("SAVE", 0, timeout_s=2.0)

    def ensure_ready(self) -> None:
        self._raise_if_faulted()
        if self.sup.status.state == NodeState.READY:
            return
        if self.sup.status.state != NodeState.ENABLED:
            raise UnitFault(f"the unit is {self.sup.state_name()}: home it first (READY needed)")
        self.sup.node_control("STOP")
        self.sup.wait_state([NodeState.READY], 3.0)

    def ensure_enabled(self) -> None:
        self._raise_if_faulted()
        if self.sup.status.state == NodeState.ENABLED:
            return
        if self.sup.status.state != NodeState.READY:
            raise UnitFault(f"the unit is {self.sup.state_name()}: home it first (READY needed)")
        self.sup.host_state = 1
        self.sup.node_control("START")
        self.sup.wait_state([NodeState.ENABLED], 1.0)

    def wait(self, seconds: float) -> None:
        time.sleep(seconds)
        self._raise_if_faulted()

    def joint_positions_mm(self) -> np.ndarray:
        return np.array(self.sup.telemetry.latest_position_mm, dtype=float)

    def stream(self, setpoints: Sequence[np.ndarray], hook: PeriodHook | None = None) -> int:
        if not setpoints:
            return 0
        streamer = SetpointStreamer(self.sup, rate_hz=1.0 / self.period_s)
        refusals_before = len(self.sup.refusals)
        state = {"k": -1, "stop": False}
        n = len(setpoints)

        def source(t: float) -> Sequence[float] | None:
            k = min(round(t / self.period_s), n)
            # Hooks run for every period index, also for ones a late
            # deadline skipped, so a measurement window keeps its length.
            while state["k"] + 1 < k and not state["stop"]:
                state["k"] += 1
                if hook is not None and hook(state["k"]):
                    state["stop"] = True
            if state["stop"] or k >= n:
                return None
            return [float(v) for v in setpoints[k]]

        def should_stop() -> bool:
            return (
                state["stop"]
                or len(self.sup.refusals) > refusals_before
                or self.sup.status.state != NodeState.ENABLED
            )

        streamer.run(source, should_stop=should_stop)
        if len(self.sup.refusals) > refusals_before:
            r = self.sup.refusals[refusals_before]
            raise Refused("configuration setpoint", int(r["result"]), int(r.get("detail", 255)))
        self._raise_if_faulted()
        if self.sup.status.state != NodeState.ENABLED:
            raise UnitFault(f"the unit left ENABLED while streaming ({self.sup.state_name()})")
        if hook is not None and not state["stop"]:
            while state["k"] + 1 < n:
                state["k"] += 1
                if hook(state["k"]):
                    break
        return streamer.stats.sent
