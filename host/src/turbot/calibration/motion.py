"""Moving a segment to a configuration and measuring it, the same way every time.

Backlash makes a measurement depend on how the robot got there, so every
measured configuration is approached the same way: along a straight line in
the segment's bend space b = phi (cos delta, sin delta) (phi = pi/2 - theta),
outward from a staging point on the *opposite* side of straight. On such a
line every joint of the segment moves monotonically in the direction it is
loaded at the target, and far enough since its last reversal that its
backlash is taken up (and its compensation transition is over). The seed's
measurements are incremental bends outward from straight (5.2.1.2); ours only
add the take-up stroke.

Speed: the planner limits, every stream period, the segment's bend rate, the
commanded joint speed and the speed the *nut* must make, which includes the
backlash compensation's offset change after a reversal (replicated on the
host, :mod:`turbot.calibration.compensator`). Without that last limit a
compensation transition of 0.6 mm makes the drives trip OVERSPEED.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from turbot import operations as ops
from turbot.calibration.compensator import MODE_OFF, MODE_SIGN, BacklashParams, Compensator
from turbot.calibration.grid import KappaGrid
from turbot.calibration.jointmap import HALF_PI, unit_joints, unit_joints_many
from turbot.calibration.tracker import Limits, Tracker, bend_vector, validate
from turbot.exitcodes import ExitCode, UserError
from turbot.profile import JOINT_COUNT, JOINT_NAMES, joint_profile
from turbot.supervisor import Supervisor

STREAM_PERIOD_S = 0.004  # 250 Hz, the profile's default host stream rate

# The unit slews a sign-model step (firmware/core/backlash.h, BacklashSlew: up
# to the joint's whole speed limit at a reversal), so it no longer trips
# OVERSPEED; but the planner below cannot put such a step inside its nut-speed
# budget (its replica sees the step as instantaneous), so a calibration motion
# with a larger step is refused: measure with the smooth model, whose
# transition the planner spreads over the path.
MAX_SIGN_STEP_MM = 0.05
SETTLE_AFTER_MOVE_S = 0.02


@dataclass(frozen=True)
class MotionLimits:
    bend_rate_rad_s: float = math.radians(45.0)
    joint_speed_mm_s: float = 2.0  # commanded joint speed
    # Nut speed (command + compensation) as a share of the profile's max speed;
    # OVERSPEED trips at 1.5x, so 0.5 leaves the PID its transient.
    nut_speed_fraction: float = 0.5
    accel_fraction: float = 0.5
    settle_s: float = 0.15
    average_s: float = 0.02
    staging_rad: float = math.radians(30.0)  # take-up stroke on the far side of straight
    tracker: Limits = field(default_factory=Limits)


@dataclass(frozen=True)
class Measurement:
    t_s: float
    psi: np.ndarray  # (6,) measured, averaged as bend vectors
    joints_mm: np.ndarray  # (10,) measured joint positions (encoder)
    commanded: np.ndarray  # (7,) what the unit was commanded


def _decay(x: np.ndarray) -> np.ndarray:
    return np.where(x > 20.0, 0.0, np.exp(-np.minimum(x, 20.0)))


def psi_from_bends(
    bends: np.ndarray, q_ins_mm: float, prev: np.ndarray | None = None
) -> np.ndarray:
    """(3, 2) bend vectors -> psi (7,); a straight segment keeps its previous delta."""
    psi = np.zeros(7)
    for s in range(3):
        u, v = bends[s]
        phi = math.hypot(u, v)
        psi[2 * s] = HALF_PI - phi
        psi[2 * s + 1] = (
            math.atan2(v, u) if phi > 1e-12 else (0.0 if prev is None else prev[2 * s + 1])
        )
    psi[6] = q_ins_mm
    return psi


def bends_from_psi(psi: np.ndarray) -> np.ndarray:
    return np.array([bend_vector(psi[2 * s], psi[2 * s + 1]) for s in range(3)])


class Motion:
    """The commanded state of the unit, its host-side model, and the motion primitives."""

    def __init__(
        self,
        sup: Supervisor,
        tracker: Tracker,
        grids: list[KappaGrid],
        backlash: list[BacklashParams],
        q_ins_mm: float,
        limits: MotionLimits | None = None,
        period_s: float = STREAM_PERIOD_S,
    ) -> None:
        self.sup = sup
        self.period_s = period_s
        self.tracker = tracker
        self.grids = grids
        self.backlash = backlash
        self.limits = limits or MotionLimits()
        self.psi = psi_from_bends(np.zeros((3, 2)), q_ins_mm)
        self.s_mm = unit_joints(grids, self.psi)
        self.comp = [Compensator() for _ in range(JOINT_COUNT)]
        self._history_known = [False] * JOINT_COUNT
        self.nut_limit_mm_s = np.array(
            [self.limits.nut_speed_fraction * joint_profile(j)["max_speed_mm_s"] for j in range(10)]
        )
        # Half the shaper's acceleration limit: the unit then follows the
        # streamed path without braking late (an overshoot would be a reversal).
        self.accel_limit_mm_s2 = np.array(
            [self.limits.accel_fraction * joint_profile(j)["max_accel_mm_s2"] for j in range(10)]
        )
        for j, p in enumerate(backlash):
            if p.mode == MODE_SIGN and p.span_mm > MAX_SIGN_STEP_MM:
                raise UserError(
                    f"joint {JOINT_NAMES[j]} uses the sign backlash model (mode 1) with a "
                    f"{p.span_mm:.3f} mm step at every reversal, which the unit slews at up to "
                    "its speed limit, outside the calibration's nut-speed budget: use the smooth "
                    "model (turbot calibrate backlash --mode smooth) or set backlash_mode 0",
                    ExitCode.USAGE,
                )

    # --- the unit, through the supervisor ---
    def now_s(self) -> float:
        return self.sup.clock.now()

    def joint_positions_mm(self) -> np.ndarray:
        return ops.joint_positions_mm(self.sup)

    def stream(self, setpoints: list[np.ndarray], hook: ops.PeriodHook | None = None) -> int:
        return ops.stream_setpoints(self.sup, setpoints, self.period_s, hook)

    def forget_history(self, joint: int) -> None:
        """The unit's compensator state is unknown (its parameters changed at rest):
        the next move assumes a full reversal."""
        self._history_known[joint] = False

    def set_grids(self, grids: list[KappaGrid]) -> None:
        self.grids = grids
        self.s_mm = unit_joints(grids, self.psi)

    # ------------------------------------------------------------ planning --
    def _joints(self, psi: np.ndarray) -> np.ndarray:
        return unit_joints(self.grids, psi)

    def _offsets(self, j: int, s: np.ndarray) -> tuple[np.ndarray, Compensator]:
        """The unit's offset for joint j along a monotone path s (M,), and the
        compensator state at its end (the firmware's update, in closed form)."""
        p = self.backlash[j]
        c = self.comp[j].copy()
        direction = int(np.sign(s[-1] - s[0]))
        if direction == 0 or p.mode == MODE_OFF:
            c.previous_s_mm = float(s[-1])
            off = np.full(len(s), c.offset_mm if p.mode != MODE_OFF else 0.0)
            return off, c
        if not self._history_known[j]:
            c.assume_worst(p, float(s[0]), direction)
            self._history_known[j] = True
        if direction != c.direction:
            c.direction = direction
            c.reversal_mm = c.previous_s_mm if c.primed else float(s[0])
            c.offset_at_reversal_mm = c.offset_mm
        d = np.abs(s - c.reversal_mm)
        base = c.offset_at_reversal_mm
        if p.mode == MODE_SIGN:
            off = np.full(len(s), p.lambda_pos_mm if direction > 0 else -p.lambda_neg_mm)
        elif direction > 0:
            span = p.lambda_pos_mm - base
            off = base + span + _decay(p.a1_per_mm * d) - (1.0 + span) * _decay(p.a2_per_mm * d)
        else:
            span = base + p.lambda_neg_mm
            off = base - (span + _decay(p.a3_per_mm * d) - (1.0 + span) * _decay(p.a4_per_mm * d))
        c.offset_mm = float(off[-1])
        c.previous_s_mm = float(s[-1])
        c.primed = True
        return off, c

    def _ray_plan(self, target: np.ndarray) -> list[np.ndarray]:
        """Setpoints along straight lines in bend space through (or toward) straight.

        Every joint moves monotonically, so the unit's compensation along the
        path is known in closed form; the path is time-parametrised under the
        bend-rate, joint-speed, nut-speed and joint-acceleration limits, from
        rest to rest.
        """
        lim = self.limits
        dt = self.period_s
        b0, b1 = bends_from_psi(self.psi), bends_from_psi(target)
        s0, s1 = self._joints(self.psi), self._joints(target)
        travel = float(np.max(np.abs(s1[:9] - s0[:9])))
        bend_len = float(np.max(np.linalg.norm(b1 - b0, axis=1)))
        if travel < 1e-7 and bend_len < 1e-9:
            return []
        # Resolve 0.5 um of the fastest joint (a step-like compensation
        # transition is ~10 um long), at least 50 points.
        m = int(min(max(50, travel / 0.0005), 20000)) + 1
        tau = np.linspace(0.0, 1.0, m)
        bends = b0[None] + tau[:, None, None] * (b1 - b0)[None]
        psi = np.zeros((m, 7))
        for s in range(3):
            u, v = bends[:, s, 0], bends[:, s, 1]
            phi = np.hypot(u, v)
            keep = target[2 * s + 1] if np.hypot(*b1[s]) > 1e-12 else self.psi[2 * s + 1]
            psi[:, 2 * s] = HALF_PI - phi
            psi[:, 2 * s + 1] = np.where(phi > 1e-12, np.arctan2(v, u), keep)
        psi[:, 6] = self.psi[6] + tau * (target[6] - self.psi[6])
        psi[-1] = target
        s_path = unit_joints_many(self.grids, psi)
        x = s_path.copy()
        states = list(self.comp)
        for j in range(9):
            off, states[j] = self._offsets(j, s_path[:, j])
            x[:, j] += off
        dtau = np.diff(tau)
        ds = np.abs(np.diff(s_path, axis=0)) / dtau[:, None]  # |ds/dtau| per interval
        dx = np.abs(np.diff(x, axis=0)) / dtau[:, None]
        with np.errstate(divide="ignore"):
            v_lim = np.full(m - 1, np.inf)
            if bend_len > 0:
                v_lim = np.minimum(v_lim, lim.bend_rate_rad_s / bend_len)
            v_lim = np.minimum(v_lim, np.min(lim.joint_speed_mm_s / ds[:, :9], axis=1))
            v_lim = np.minimum(v_lim, np.min(self.nut_limit_mm_s[None, :9] / dx[:, :9], axis=1))
            a_lim = np.min(self.accel_limit_mm_s2[None, :9] / ds[:, :9], axis=1)
            if target[6] != self.psi[6]:
                v_lim = np.minimum(v_lim, self.nut_limit_mm_s[9] / ds[:, 9])
                a_lim = np.minimum(a_lim, self.accel_limit_mm_s2[9] / ds[:, 9])
        # Speed at the nodes: at rest at both ends, accel-limited in between.
        v = np.zeros(m)
        for k in range(1, m):
            v[k] = min(v_lim[k - 1], math.sqrt(v[k - 1] ** 2 + 2.0 * a_lim[k - 1] * dtau[k - 1]))
        v[-1] = 0.0
        for k in range(m - 2, 0, -1):
            v[k] = min(v[k], math.sqrt(v[k + 1] ** 2 + 2.0 * a_lim[k] * dtau[k]))
        # Time at the nodes (trapezoidal in speed), then one setpoint per period.
        mean_v = 0.5 * (v[1:] + v[:-1])
        seg_t = np.where(mean_v > 0, dtau / np.maximum(mean_v, 1e-300), 0.0)
        t = np.concatenate([[0.0], np.cumsum(seg_t)])
        n = max(1, math.ceil(t[-1] / dt))
        ts = np.minimum(np.arange(1, n + 1) * dt, t[-1])
        taus = np.interp(ts, t, tau)
        # Sample in bend space (never interpolate delta: it wraps at +-pi).
        out = []
        keep = psi[-1]
        for tk in taus:
            b = b0 + tk * (b1 - b0)
            p = psi_from_bends(b, self.psi[6] + tk * (target[6] - self.psi[6]), keep)
            out.append(p)
        out[-1] = np.array(target, dtype=float)
        for j in range(9):
            self.comp[j] = states[j]
        self.psi = out[-1]
        self.s_mm = s1
        return out

    def plan(self, target: np.ndarray) -> list[np.ndarray]:
        """Setpoints (one per stream period) from the commanded psi to target.

        A move between two bend planes of a segment goes through straight, so
        every leg is a ray and every joint moves monotonically on it.
        """
        target = np.asarray(target, dtype=float)
        b0, b1 = bends_from_psi(self.psi), bends_from_psi(target)
        via = target.copy()
        need_via = False
        for s in range(3):
            cross = b0[s, 0] * b1[s, 1] - b0[s, 1] * b1[s, 0]
            n0, n1 = np.hypot(*b0[s]), np.hypot(*b1[s])
            if n0 > 1e-9 and n1 > 1e-9 and abs(cross) > 1e-9 * n0 * n1:
                need_via = True
                via[2 * s] = HALF_PI
                via[2 * s + 1] = self.psi[2 * s + 1]
            else:
                via[2 * s], via[2 * s + 1] = self.psi[2 * s], self.psi[2 * s + 1]
        out: list[np.ndarray] = []
        if need_via:
            via[6] = self.psi[6]
            out += self._ray_plan(via)
        out += self._ray_plan(target)
        return out

    # -------------------------------------------------------------- motion --
    def move_to(self, target: np.ndarray, hook=None) -> list[np.ndarray]:
        """Stream the planned path; returns the setpoints (hook(k) after each period)."""
        path = self.plan(np.asarray(target, dtype=float))
        self.stream(path, hook)
        if path:
            # The unit lags a stream by its interpolation period and its
            # shaper: hold until it is there, or a STOP right after would stop
            # it short (and the last few um would come back: a reversal).
            self.hold(SETTLE_AFTER_MOVE_S)
        return path

    def hold(self, seconds: float, hook=None) -> None:
        n = max(1, round(seconds / self.period_s))
        self.stream([self.psi] * n, hook)

    def measure(self) -> Measurement:
        """Hold, let the joints settle, then average the tracker (every sample validated)."""
        lim = self.limits
        self.hold(lim.settle_s)
        n = max(1, round(lim.average_s / self.period_s))
        bends = np.zeros((3, 2))
        joints = np.zeros(JOINT_COUNT)
        count = {"n": 0}

        def sample(_k: int) -> None:
            psi = validate(self.tracker.read(), self.now_s(), lim.tracker)
            for s in range(3):
                bends[s] += bend_vector(psi[2 * s], psi[2 * s + 1])
            joints[:] += self.joint_positions_mm()
            count["n"] += 1

        self.stream([self.psi] * n, sample)
        m = psi_from_bends(bends / count["n"], 0.0)[:6]
        return Measurement(self.now_s(), m, joints / count["n"], self.psi.copy())

    # ------------------------------------------------------------ helpers --
    def segment_target(self, segment: int, theta_rad: float, delta_rad: float) -> np.ndarray:
        """The commanded psi with one segment changed, the others straight."""
        psi = self.psi.copy()
        for s in range(3):
            psi[2 * s] = HALF_PI
        psi[2 * segment] = theta_rad
        psi[2 * segment + 1] = math.remainder(delta_rad, 2.0 * math.pi)
        return psi

    def straighten(self, segment: int) -> None:
        """Straight with the slack taken up the same way every time: in from the
        far side of the bend plane delta = 0 (every backbone travels at least
        r phi / 2 on the way, so its compensation transition is over). Segment 3
        rides on segment 2: this is how segment 2 is made truly straight
        before segment 3 is measured."""
        self.stage(segment, 0.0)
        self.move_to(self.segment_target(segment, HALF_PI, 0.0))

    def stage(self, segment: int, delta_rad: float) -> None:
        """To the take-up point across straight from the bend plane delta."""
        self.move_to(
            self.segment_target(segment, HALF_PI - self.limits.staging_rad, delta_rad + math.pi)
        )
