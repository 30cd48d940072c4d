"""Motion helpers shared by jog, move and demo: enabling, arrival, tracking."""

from __future__ import annotations

import contextlib
import math
import time
from collections.abc import Iterator

import numpy as np

from turbot.exitcodes import ExitCode, UserError
from turbot.supervisor import NodeState, SetpointStreamer, Supervisor, UnitFault
from turbot.trajectories import Trajectory


@contextlib.contextmanager
def enabled(sup: Supervisor, keep: bool = False) -> Iterator[None]:
    """ENABLED for the duration (START if READY; back to READY after unless keep)."""
    state = sup.status.state
    started = False
    if state == NodeState.READY:
        sup.node_control("START")
        sup.wait_state([NodeState.ENABLED], 1.0)
        started = True
    elif state != NodeState.ENABLED:
        raise UserError(
            f"the unit is {sup.state_name()}: motion needs READY or ENABLED"
            + (" (home it first: turbot home)" if state == NodeState.PREOP else ""),
            ExitCode.REFUSED,
        )
    try:
        yield
    finally:
        if started and not keep and sup.status.state == NodeState.ENABLED:
            sup.node_control("STOP")


def measured_configuration(sup: Supervisor, timeout_s: float = 0.5) -> np.ndarray:
    """psi (7,) from CONFIG_STATUS and the insertion joint's position."""
    t = sup.telemetry
    ok = sup.wait_for(
        lambda: (
            bool(np.all(np.isfinite(t.latest_config))) and math.isfinite(t.latest_position_mm[9])
        ),
        timeout_s,
    )
    if not ok:
        raise UnitFault("no configuration status from the unit")
    return np.concatenate([t.latest_config, [t.latest_position_mm[9]]])


def stream(
    sup: Supervisor, traj: Trajectory, rate_hz: float, settle_s: float = 0.3
) -> SetpointStreamer:
    """Stream a trajectory and end the stream deliberately.

    After the last point the final setpoint is held for ``settle_s``, then STOP
    goes out at once: the setpoint watchdog (fed only by setpoints) would
    otherwise stop the unit with WATCHDOG_TIMEOUT as soon as the host falls
    silent. The unit ends in READY, holding. Stops early and raises if the
    unit faults or refuses a setpoint.
    """
    streamer = SetpointStreamer(sup, rate_hz)
    refusals_before = len(sup.refusals)

    def stop() -> bool:
        return sup.status.state != NodeState.ENABLED or len(sup.refusals) > refusals_before

    end = traj.duration_s
    streamer.run(lambda t: traj.at(min(t, end)), duration_s=end + settle_s, should_stop=stop)
    end_stream(sup, refusals_before, "configuration setpoint", "while streaming")
    return streamer


def end_stream(sup: Supervisor, refusals_before: int, what: str, during: str) -> None:
    """End a setpoint stream deliberately and report why it stopped, if it did.

    STOP goes out while the unit is still ENABLED: refused groups do not feed
    the setpoint watchdog, so silence from here on would fault the unit. The
    verdict waits for a heartbeat sent after the stream ended (the state seen
    so far may be one heartbeat old). A fault the unit latched is the cause and
    is reported before any refusal, because every setpoint after a fault is
    refused with WRONG_STATE.
    """
    if sup.status.state == NodeState.ENABLED:
        sup.node_control("STOP")
    ended = time.monotonic()
    sup.wait_for(lambda: sup.status.last_heartbeat > ended, 0.5)
    if sup.status.state not in (NodeState.READY, NodeState.ENABLED):
        raised = [f for f in sup.faults if f.active]
        faults = "; ".join(f.words() for f in raised[-3:]) or sup.state_name()
        raise UnitFault(f"the unit stopped {during}: {faults}")
    if len(sup.refusals) > refusals_before:
        from turbot.supervisor import Refused

        r = sup.refusals[refusals_before]
        raise Refused(what, int(r["result"]), int(r.get("detail", 255)))
