"""Fault injection: the derived bounds and the measurements, shared by
tests/faults and the reliability benchmark (`turbot bench reliability`).

Two rigs. The lockstep SIL (:mod:`turbot.sil`) gives exact, timing-free
answers (which tick the watchdog fired in, which frame was refused with which
code). The process rig (:class:`ProcessRig`) is the real `turbot-fw` on the
sim bus with sim_can's fault injection (drop, babble, bus-off), for what is
about the transport and the processes; its times are wall clock.

Bounds come from the actuation profile, never from a run:

- watchdog stop: the unit checks the timeout once per tick, strictly after
  it (``expired`` is ``>``), so it starts stopping at most one tick after
  ``setpoint_watchdog_ms``: ``watchdog_ms + tick_ms``.
- stop distance of joint j, moving at most at v_max when the stream falls
  silent: it may keep going at v_max until the watchdog fires (watchdog + one
  tick), then brakes at a_max: ``v_max * (watchdog + tick) + v_max^2 / (2 a_max)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from turbot import profile as prof
from turbot.profile import JOINT_COUNT

HALF_PI = math.pi / 2
STREAM_HZ = 250.0
STREAM_PERIOD_TICKS = 4  # 250 Hz on the 1 kHz tick


# ----------------------------------------------------------------- bounds --
def tick_ms() -> float:
    return 1000.0 / float(prof.profile()["control"]["tick_hz"])


def watchdog_ms() -> float:
    return float(prof.profile()["control"]["setpoint_watchdog_ms"])


def watchdog_stop_bound_ms() -> float:
    """The watchdog starts the stop at most one tick after its timeout."""
    return watchdog_ms() + tick_ms()


def max_speed_mm_s(joint: int) -> float:
    return float(prof.joint_profile(joint)["max_speed_mm_s"])


def max_accel_mm_s2(joint: int) -> float:
    return float(prof.joint_profile(joint)["max_accel_mm_s2"])


def stop_distance_bound_mm(joint: int) -> float:
    """v_max (watchdog + tick) + v_max^2 / (2 a_max), from the profile."""
    v, a = max_speed_mm_s(joint), max_accel_mm_s2(joint)
    return v * watchdog_stop_bound_ms() * 1e-3 + v * v / (2.0 * a)


def stop_distance_bounds_mm() -> np.ndarray:
    return np.array([stop_distance_bound_mm(j) for j in range(JOINT_COUNT)])


def stream_step_bound_mm(joint: int, period_s: float = 1.0 / STREAM_HZ) -> float:
    """The largest change a joint can make in one stream period at its speed limit:
    a step larger than this between the measured configuration and a first
    setpoint is a jump."""
    return max_speed_mm_s(joint) * period_s


# -------------------------------------------------------------- SIL rigs --
def sil_streaming_unit(seed: int = 9, groups: int = 60, q_ins_mm: float = 0.5):
    """A homed, ENABLED SIL unit that has streamed `groups` straight groups at
    250 Hz with the insertion out of the sheath (bends allowed); the host
    heartbeat runs at 10 Hz. Returns (unit, tick the last group was consumed)."""
    from turbot import sil

    u = sil.SilUnit(seed=seed)
    if not u.home():
        raise RuntimeError(f"SIL homing failed: {u.state} {u.faults()}")
    u.enable()
    for _ in range(groups):
        u.send_group([HALF_PI] * 3, [0.0] * 3, q_ins_mm, period_ms=4.0)
        u.step(STREAM_PERIOD_TICKS)
    if u.state != "ENABLED":
        raise RuntimeError(f"SIL unit not streaming: {u.state} {u.faults()}")
    # A group injected before step(4) is consumed in the first of those ticks.
    return u, u.ticks - (STREAM_PERIOD_TICKS - 1)


@dataclass
class WatchdogStop:
    """The stream falls silent while joints move at speed (a jog on top)."""

    detect_ms: float  # last fresh group -> the unit starts its controlled stop
    fault_ms: float  # last fresh group -> WATCHDOG_TIMEOUT latched (at rest)
    fault_value_s: float  # the unit's own FAULT_REPORT.value (s since the last feed)
    distance_mm: np.ndarray  # per joint, |rest - position when the stream fell silent|
    peak_speed_mm_s: np.ndarray  # per joint, the fastest commanded speed after silence
    hold_drift_mm: np.ndarray  # per joint, motion during 300 ms of hold after the fault
    reports: list[int]  # active FAULT_REPORT codes
    drives_powered: bool
    trace_t_ms: np.ndarray = field(repr=False, default_factory=lambda: np.zeros(0))
    trace_mm: np.ndarray = field(repr=False, default_factory=lambda: np.zeros((0, JOINT_COUNT)))


# The joints moving at speed when the stream stops: one per segment (a single
# backbone pushed bends its segment, within the plant's effort) and the
# insertion, each jogged at its own speed limit (speed 0 = the joint's limit).
MOVING_JOINTS = (1, 4, 7, 9)


def sil_watchdog_stop(seed: int = 9) -> WatchdogStop:
    u, silent_tick = sil_streaming_unit(seed)
    start = np.array([u.measured_mm(j) for j in range(JOINT_COUNT)])
    for j in MOVING_JOINTS:
        lo, hi = prof.joint_limits_mm(j)
        target = 0.8 * hi if j != 9 else start[9] + 20.0
        u.send("JOINT_SETPOINT", joint_index=j, target_mm=target, speed_limit_mm_s=0.0)
    refused = [r for r in u.results() if r["result"] != 0]
    if refused:
        raise RuntimeError(f"jogs refused: {refused}")
    t, rows, speeds = [], [], []
    stop_tick = fault_tick = None
    for _ in range(600):
        u.step(1, chunk=1)
        t.append(u.ticks - silent_tick)
        rows.append([u.measured_mm(j) for j in range(JOINT_COUNT)])
        speeds.append([abs(u.setpoint_velocity_mm_s(j)) for j in range(JOINT_COUNT)])
        if stop_tick is None and u.watchdog_stopping:
            stop_tick = u.ticks
        if fault_tick is None and u.state == "FAULT":
            fault_tick = u.ticks
        if fault_tick is not None and u.ticks - fault_tick >= 300:
            break
    if stop_tick is None or fault_tick is None:
        raise RuntimeError(f"the watchdog did not stop the unit: {u.state} {u.faults()}")
    trace = np.array(rows)
    at_fault = trace[np.array(t) == fault_tick - silent_tick][0]
    reports = [f.signals for f in u.recv("FAULT_REPORT")]
    value = next(
        (r["value"] for r in reports if r["active"] and r["code"] == u.code("WATCHDOG_TIMEOUT")),
        math.nan,
    )
    return WatchdogStop(
        detect_ms=(stop_tick - silent_tick) * tick_ms(),
        fault_ms=(fault_tick - silent_tick) * tick_ms(),
        fault_value_s=float(value),
        distance_mm=np.abs(trace[-1] - start),
        peak_speed_mm_s=np.max(np.array(speeds), axis=0),
        hold_drift_mm=np.abs(trace[-1] - at_fault),
        reports=[int(r["code"]) for r in reports if r["active"]],
        drives_powered=u.drives_powered,
        trace_t_ms=np.array(t, dtype=float) * tick_ms(),
        trace_mm=trace,
    )


@dataclass
class EstopRun:
    latency_ticks: int  # e-stop frame injected -> drives off, plant duty 0
    state_after: str
    refused_while_estop: list[int]  # result codes of the groups sent during the e-stop
    pending_ins_result: int  # the INS of the group queued before the e-stop, after release
    moved_after_release_mm: np.ndarray  # per joint, max |position - at release| until a fresh stream
    fresh_stream_applied: bool
    trace_t_ms: np.ndarray = field(repr=False, default_factory=lambda: np.zeros(0))
    trace_mm: np.ndarray = field(repr=False, default_factory=lambda: np.zeros((0, JOINT_COUNT)))
    estop_t_ms: float = 0.0
    release_t_ms: float = 0.0


def _bend_group(u, k: int, q_ins_mm: float) -> int:
    """Group k of a seg-1 bend of 20 deg/s (joints 0-2 at ~0.6 mm/s)."""
    theta = HALF_PI - math.radians(20.0) * k * 0.004
    return u.send_group([theta, HALF_PI, HALF_PI], [0.0] * 3, q_ins_mm, period_ms=4.0)


def sil_estop(seed: int = 5, q_ins_mm: float = 0.5) -> EstopRun:
    """E-stop while streaming at 250 Hz; SEG1..3 of the next group are queued
    in the unit when it arrives, and the host keeps streaming through it."""
    u, _ = sil_streaming_unit(seed, q_ins_mm=q_ins_mm)
    t0 = u.ticks
    t, rows = [], []

    def sample() -> None:
        t.append(u.ticks - t0)
        rows.append([u.measured_mm(j) for j in range(JOINT_COUNT)])

    k = 0
    for _ in range(100):  # 0.4 s of a bending stream
        k += 1
        _bend_group(u, k, q_ins_mm)
        for _ in range(STREAM_PERIOD_TICKS):
            u.step(1, chunk=1)
            sample()
    # The next group's segment frames arrive, and in the same tick the e-stop.
    k += 1
    pending = u.next_counter("CONFIG_GROUP")
    theta = HALF_PI - math.radians(20.0) * k * 0.004
    for s, name in enumerate(("CONFIG_SETPOINT_SEG1", "CONFIG_SETPOINT_SEG2", "CONFIG_SETPOINT_SEG3")):
        u.send(name, counter=pending, theta_rad=theta if s == 0 else HALF_PI, delta_rad=0.0)
    estop_tick = u.ticks
    u.estop()
    latency = None
    u.results()
    for _ in range(20):
        u.step(1, chunk=1)
        sample()
        if latency is None and not u.drives_powered and not u.plant_enabled:
            if all(u.plant_duty(j) == 0.0 for j in range(JOINT_COUNT)):
                latency = u.ticks - estop_tick
    state_after = u.state
    # The host streams on for 50 ms: every group refused, none applied.
    for _ in range(12):
        k += 1
        _bend_group(u, k, q_ins_mm)
        u.step(STREAM_PERIOD_TICKS)
        sample()
    refused = [int(r["result"]) for r in u.results()]
    u.node_control("ESTOP_RELEASE")
    u.step(2)
    u.node_control("CLEAR_FAULTS")
    u.step(2)
    u.node_control("START")
    u.step(2)
    release_tick = u.ticks
    here = np.array([u.measured_mm(j) for j in range(JOINT_COUNT)])
    u.results()
    # The queued group's INS now arrives (a late frame of the old stream).
    frame_id, data = u.encode(
        "CONFIG_SETPOINT_INS", counter=pending, q_ins_mm=q_ins_mm, period_ms=4.0
    )
    u.inject(frame_id, data)
    moved = np.zeros(JOINT_COUNT)
    for _ in range(300):
        u.step(1, chunk=1)
        sample()
        moved = np.maximum(moved, np.abs(np.array(rows[-1]) - here))
    ins_results = [int(r["result"]) for r in u.results()]
    # A fresh stream (the measured, straight-ish hold) is applied.
    before = u.setpoint_mm(0)
    for _ in range(30):
        u.send_group([HALF_PI] * 3, [0.0] * 3, q_ins_mm, period_ms=4.0)
        u.step(STREAM_PERIOD_TICKS)
        sample()
    applied = u.state == "ENABLED" and abs(u.setpoint_mm(0) - before) > 1e-4
    return EstopRun(
        latency_ticks=-1 if latency is None else latency,
        state_after=state_after,
        refused_while_estop=refused,
        pending_ins_result=ins_results[0] if ins_results else 0,
        moved_after_release_mm=moved,
        fresh_stream_applied=applied,
        trace_t_ms=np.array(t, dtype=float) * tick_ms(),
        trace_mm=np.array(rows),
        estop_t_ms=(estop_tick - t0) * tick_ms(),
        release_t_ms=(release_tick - t0) * tick_ms(),
    )


@dataclass
class RefusalCase:
    name: str
    expected: list[str]  # result codes the unit must answer, in order
    answered: list[str]  # what it answered
    counted: dict[str, int]  # RxStats deltas
    setpoint_change_mm: float  # max over joints of |setpoint after - before|
    state: str


SEGMENTS = ("CONFIG_SETPOINT_SEG1", "CONFIG_SETPOINT_SEG2", "CONFIG_SETPOINT_SEG3")
BENT_THETA = HALF_PI - 0.3  # 17 deg of seg-1 bend: ~0.5 mm on joints 0-2 if it were applied


def _group_frames(u, counter: int, theta1: float, q_ins_mm: float) -> list[tuple[int, bytes]]:
    frames = [
        u.encode(name, counter, theta_rad=theta1 if s == 0 else HALF_PI, delta_rad=0.0)
        for s, name in enumerate(SEGMENTS)
    ]
    frames.append(u.encode("CONFIG_SETPOINT_INS", counter, q_ins_mm=q_ins_mm, period_ms=4.0))
    return frames


def _flip_crc(frame: tuple[int, bytes]) -> tuple[int, bytes]:
    frame_id, data = frame
    return frame_id, bytes([data[0] ^ 0x5A]) + data[1:]


def sil_refusals(seed: int = 3, q_ins_mm: float = 0.5) -> list[RefusalCase]:
    """Bad command frames between good groups of a straight stream; each bad
    group asks for a 17 deg bend, so applying one would move joints 0-2 by
    ~0.5 mm. The good groups between the cases keep the watchdog fed."""
    u, _ = sil_streaming_unit(seed, q_ins_mm=q_ins_mm)
    cases: list[RefusalCase] = []
    last = u.counters["CONFIG_GROUP"]

    def good() -> int:
        nonlocal last
        last = (last + 1) & 0xFF
        u.counters["CONFIG_GROUP"] = last
        for f in _group_frames(u, last, HALF_PI, q_ins_mm):
            u.inject(*f)
        u.step(STREAM_PERIOD_TICKS)
        return last

    def case(name: str, expected: list[str], frames: list[tuple[int, bytes]]) -> None:
        u.results()
        before_stats = u.rx_stats()
        before = np.array([u.setpoint_mm(j) for j in range(JOINT_COUNT)])
        for f in frames:
            u.inject(*f)
        u.step(STREAM_PERIOD_TICKS)
        after = np.array([u.setpoint_mm(j) for j in range(JOINT_COUNT)])
        stats = u.rx_stats()
        cases.append(
            RefusalCase(
                name,
                expected,
                [u.code_name(int(r["result"])) for r in u.results()],
                {k: stats[k] - before_stats[k] for k in stats if stats[k] != before_stats[k]},
                float(np.max(np.abs(after - before))),
                u.state,
            )
        )
        good()

    good()
    nxt = (last + 1) & 0xFF
    frames = _group_frames(u, nxt, BENT_THETA, q_ins_mm)
    case("bad CRC on a segment frame", ["BAD_CRC", "INCOMPLETE_GROUP"],
         [frames[0], _flip_crc(frames[1]), frames[2], frames[3]])
    nxt = (last + 1) & 0xFF
    frames = _group_frames(u, nxt, BENT_THETA, q_ins_mm)
    case("bad CRC on the commit frame", ["BAD_CRC"], frames[:3] + [_flip_crc(frames[3])])
    # The last applied group's counter again, asking for the bend.
    case("duplicated group (same counter, new content)", ["DUPLICATE_COUNTER"],
         _group_frames(u, last, BENT_THETA, q_ins_mm))
    case("duplicated frames (a replay of the last group)", ["DUPLICATE_COUNTER"],
         _group_frames(u, last, HALF_PI, q_ins_mm))
    # Commit before its segments: incomplete; the segments left behind never
    # complete a later group (each INS checks its own counter's slots).
    nxt = (last + 1) & 0xFF
    frames = _group_frames(u, nxt, BENT_THETA, q_ins_mm)
    case("reordered frames (INS before its segments)", ["INCOMPLETE_GROUP"],
         [frames[3], frames[0], frames[1], frames[2]])
    # Two groups swapped on the way: the newer is applied (straight), the
    # older arrives after it and is stale.
    older = (last + 1) & 0xFF
    newer = (last + 2) & 0xFF
    u.counters["CONFIG_GROUP"] = newer
    frames_old = _group_frames(u, older, BENT_THETA, q_ins_mm)
    frames_new = _group_frames(u, newer, HALF_PI, q_ins_mm)
    last = newer
    case("reordered groups (an older group after a newer one)", ["STALE_COUNTER"],
         frames_new + frames_old)
    case("stale group (counter 5 behind)", ["STALE_COUNTER"],
         _group_frames(u, (last - 5) & 0xFF, BENT_THETA, q_ins_mm))
    # Beyond the 15-group loss window ahead: stale as well, not a skip ahead.
    case("counter jump beyond the loss window", ["STALE_COUNTER"],
         _group_frames(u, (last + 40) & 0xFF, BENT_THETA, q_ins_mm))
    # A command frame (a jog) with a bad CRC: refused, not applied.
    jid, jdata = u.encode("JOINT_SETPOINT", joint_index=0, target_mm=1.0, speed_limit_mm_s=0.0)
    case("jog with a bad CRC", ["BAD_CRC"], [_flip_crc((jid, jdata))])
    jid, jdata = u.encode("JOINT_SETPOINT", joint_index=0, target_mm=1.0, speed_limit_mm_s=0.0)
    case("jog truncated (bad length)", ["BAD_LENGTH"], [(jid, jdata[:5])])
    return cases
