"""Motion helpers shared by jog, move and demo: enabling, arrival, tracking."""

from __future__ import annotations

import contextlib
import math
import time
from collections.abc import Iterator

import numpy as np

from turbot.control.guard import UnitRules, bent_segments, where_stopped
from turbot.exitcodes import ExitCode, UserError
from turbot.supervisor import NodeState, Refused, SetpointStreamer, Supervisor, UnitFault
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
    except BaseException:
        # The unit may be unreachable (that may be why we are leaving): a
        # failed STOP must not hide the reason.
        if started and not keep and sup.status.state == NodeState.ENABLED:
            with contextlib.suppress(UserError):
                sup.node_control("STOP")
        raise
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


@contextlib.contextmanager
def stop_on_interrupt(sup: Supervisor) -> Iterator[None]:
    """Ctrl-C stops the unit (STOP: a hold, or homing aborted) before exiting."""
    try:
        yield
    except KeyboardInterrupt:
        raise UserError(f"interrupted: {sup.stop_motion()}", ExitCode.INTERRUPTED) from None


def read_rules(sup: Supervisor, *psi: np.ndarray) -> UnitRules:
    """The unit's rules, with the kappa grids of the segments bent in psi."""
    bent = sorted({s for p in psi for s in bent_segments(p)})
    return UnitRules.from_supervisor(sup, bent)


def refused_mid_motion(sup: Supervisor, exc: Refused, rules: UnitRules | None) -> UserError:
    """A refusal after motion began, with where the unit stopped and how to get off."""
    sup.wait_for(lambda: False, 0.2)  # the hold settles; fresh telemetry
    q = np.array(sup.telemetry.latest_position_mm)
    psi = np.concatenate([sup.telemetry.latest_config, [q[9]]])
    if not (np.all(np.isfinite(q)) and np.all(np.isfinite(psi))):
        return exc
    error = UserError(f"{exc}: {where_stopped(q, psi, exc.name, exc.detail, rules)}", exc.code)
    return error


def stream(
    sup: Supervisor,
    traj: Trajectory,
    rate_hz: float,
    settle_s: float = 0.3,
    rules: UnitRules | None = None,
) -> SetpointStreamer:
    """Stream a trajectory and end the stream deliberately.

    After the last point the final setpoint is held for ``settle_s``, then STOP
    goes out at once: the setpoint watchdog (fed only by setpoints) would
    otherwise stop the unit with WATCHDOG_TIMEOUT as soon as the host falls
    silent. The unit ends in READY, holding. Stops early and raises if the
    unit faults (its FAULT_REPORT, or its heartbeat's state), restarts or
    refuses a setpoint.
    """
    streamer = SetpointStreamer(sup, rate_hz)
    refusals_before = len(sup.refusals)
    faults_before = len(sup.faults)
    restarts_before = len(sup.status.restarts)

    def stop() -> bool:
        return (
            sup.status.state != NodeState.ENABLED
            or len(sup.refusals) > refusals_before
            or any(f.active for f in sup.faults[faults_before:])
            or len(sup.status.restarts) > restarts_before
            or sup.heartbeat_age_s() > HEARTBEAT_STALE_S
        )

    end = traj.duration_s
    streamer.run(lambda t: traj.at(min(t, end)), duration_s=end + settle_s, should_stop=stop)
    try:
        end_stream(
            sup,
            refusals_before,
            "configuration setpoint",
            "while streaming",
            faults_before=faults_before,
            restarts_before=restarts_before,
        )
    except Refused as exc:
        raise refused_mid_motion(sup, exc, rules) from None
    return streamer


# A unit heartbeat older than this (10 Hz heartbeats) means the unit is not
# heard any more: dead, bus-off, or starved by higher-priority traffic.
HEARTBEAT_STALE_S = 0.5


def end_stream(
    sup: Supervisor,
    refusals_before: int,
    what: str,
    during: str,
    faults_before: int | None = None,
    restarts_before: int | None = None,
) -> None:
    """End a setpoint stream deliberately and report why it stopped, if it did.

    STOP goes out while the unit is still ENABLED: refused groups do not feed
    the setpoint watchdog, so silence from here on would fault the unit. The
    verdict waits for a heartbeat sent after the stream ended (the state seen
    so far may be one heartbeat old). A restart of the unit comes first (it
    explains everything after it); then a fault the unit latched, because
    every setpoint after a fault is refused with WRONG_STATE. When the unit's
    heartbeat has stopped, the message says so and names the busiest
    identifier on the bus: a node flooding the bus at a higher priority
    starves the setpoints (the watchdog stops the unit) and the heartbeat.
    """
    from turbot.supervisor import NoUnit

    def check_restart() -> None:
        if restarts_before is not None and len(sup.status.restarts) > restarts_before:
            raise UnitFault(
                f"the unit restarted {during} (its uptime went back to "
                f"{sup.status.uptime_s:.2f} s): it is {sup.state_name()} and has forgotten "
                "its homing; home it again (turbot home)"
            )

    check_restart()
    new_faults = (
        [] if faults_before is None else [f for f in sup.faults[faults_before:] if f.active]
    )
    if sup.status.state == NodeState.ENABLED:
        try:
            sup.node_control("STOP")
        except NoUnit:
            if not new_faults and sup.heartbeat_age_s() < HEARTBEAT_STALE_S:
                raise
    ended = time.monotonic()
    sup.wait_for(lambda: sup.status.last_heartbeat > ended, 0.5)
    # A restarted unit refuses the setpoints (NOT_HOMED) before its first
    # heartbeat tells why: judge after that heartbeat.
    check_restart()
    silent = sup.heartbeat_age_s() > HEARTBEAT_STALE_S
    if silent:
        raise UnitFault(silent_unit_message(sup, during, new_faults))
    if new_faults or sup.status.state not in (NodeState.READY, NodeState.ENABLED):
        raised = new_faults or [f for f in sup.faults if f.active]
        faults = "; ".join(f.words() for f in raised[-3:]) or sup.state_name()
        raise UnitFault(f"the unit stopped {during}: {faults}")
    if len(sup.refusals) > refusals_before:
        from turbot.supervisor import Refused

        r = sup.refusals[refusals_before]
        raise Refused(what, int(r["result"]), int(r.get("detail", 255)))


def silent_unit_message(sup: Supervisor, during: str, faults: list) -> str:
    """Why a unit stopped being heard, as far as the host can tell.

    Frames from the unit stopped, so the latest state is old. The setpoints
    go the same way as the unit's frames (the same bus), so the unit's
    setpoint watchdog stops it whatever the cause: say so, and name the
    busiest identifier heard meanwhile (a babbling node at a higher priority
    than the setpoints starves them and the heartbeat alike).
    """
    age = sup.heartbeat_age_s()
    message = (
        f"the unit went silent {during}: no heartbeat for {age:.1f} s (last state "
        f"{sup.state_name()})"
    )
    if faults:
        message += "; it reported " + "; ".join(f.words() for f in faults[-3:])
    else:
        message += (
            "; setpoints cannot reach it either, so its setpoint watchdog stops it "
            "(WATCHDOG_TIMEOUT, reported when it is heard again)"
        )
    frame_id, rate, share, load = sup.bus_census(0.3)
    if frame_id < 0:
        return message + "; nothing heard on the bus (cable, bus-off or the unit is down)"
    message += (
        f"; bus load at least {load:.0%}: id 0x{frame_id:03X} takes {share:.0%} of the "
        f"frames heard ({rate:.0f} frames/s)"
    )
    if frame_id < sup.codec.message("CONFIG_SETPOINT_SEG1").frame_id:
        message += ", above the setpoints' priority: the setpoints are starved"
    return message
