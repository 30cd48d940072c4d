"""Backlash identification: lambda+/lambda- and the transitions of Eq. 8.64 (seed 8.6.2).

Experiment, per segment, with the segment's compensation off: the segment is
bent back and forth through straight along the bend plane of each of its three
backbones in turn (that backbone travels r phi, the other two r phi / 2 the
other way), +-amplitude, so every joint reverses at every stroke end and
crosses its whole dead-zone on every stroke. Each stream period the tracker's
bend and the joints' measured (encoder) positions are recorded.

Model, per joint b and sample k (joint space, mm):

    s_b - lost_b - rho_b(sgn y_b) y_b - g_b phi^2 y_b = y_b + c    (projected: P(...) = 0)

s_b is the nut (measured joint), y_b = r cos(delta_m + (b-1) 2pi/3)(theta_m - pi/2)
the Eq. 4.1 joint travel of the *measured* bend, rho_b and g_b a small elastic
loss (compression and tension apart, growing with the bend phi), c a common mode no
bend measurement can see
(P removes it). lost_b is the lost motion of Eq. 8.64 after each reversal at
distance d since the reversal (our reading of the equation, as the firmware's
backlash.h: from the value at the reversal to lambda+ / -lambda-). For given
exponents lost_b is linear in (lambda+, lambda-), so the fit is a linear least
squares; the exponents (a1 = a2, a3 = a4: the clean exponential) are found by
a 1-D search per joint around a shared one. The plain lambda of Eq. 5.10 is
the same fit with the transition a step. The common mode of (lambda+ - lambda-)
over a segment's three joints shifts every joint alike, which no bend can show:
it is fixed by requiring it to be zero.

What is written. The fit describes the backlash, i.e. how the backbone lags the
nut after a reversal. The compensation must be its inverse (the nut has to
cross the dead-zone before the backbone moves): for a transition of rate a over
a span L (lambda+ + lambda-), the inverse starts with a jump when a L >= 1 (the
backbone stands still while the nut crosses, a dead-zone), which the smooth
model writes as the seed's "approximately a step", a = STEP_PER_MM (8.6.2,
Fig. 8.12); otherwise it is again an exponential, of rate a / (1 - a L).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from turbot.calibration.compensator import MODE_OFF, MODE_SIGN, MODE_SMOOTH, BacklashParams
from turbot.calibration.jointmap import BACKBONE_ANGLES, HALF_PI, pitch_radius_mm, unit_joints
from turbot.calibration.motion import Motion
from turbot.calibration.tracker import FrozenDetector, bend_vector, validate
from turbot.exitcodes import ExitCode, UserError
from turbot.profile import JOINT_NAMES

STEP_PER_MM = 300.0  # seed 8.6.2: a1 = a2 = 300 is approximately a step
STEP = (math.inf, math.inf)
MAX_AMPLITUDE_DEG = 60.0  # the workspace edge, theta = pi/6
Progress = Callable[[float, str], None]


@dataclass(frozen=True)
class BacklashConfig:
    segments: tuple[int, ...] = (0, 1, 2)
    amplitude_deg: float = 35.0
    strokes: int = 5  # the first takes the slack up and is not fitted
    bend_rate_deg_s: float = 30.0
    mode: int = MODE_SMOOTH  # what is written: MODE_SMOOTH or MODE_SIGN
    exponents_per_mm: tuple[float, ...] = tuple(float(x) for x in np.logspace(-0.5, 2.5, 31))


@dataclass
class Samples:
    segment: int
    s_mm: np.ndarray  # (K, 3) measured joints of the segment
    y_mm: np.ndarray  # (K, 3) Eq. 4.1 travel of the measured bend
    stroke: np.ndarray  # (K,) stroke index
    direction: np.ndarray  # (S, 3) commanded direction of each joint per stroke
    start_mm: np.ndarray  # (S, 3) measured joint at the start of each stroke


@dataclass
class JointFit:
    joint: int
    lambda_pos_mm: float
    lambda_neg_mm: float
    transition_per_mm: tuple[float, float]  # (a1 = a3, a2 = a4) of the backlash's transition
    compensation_per_mm: float  # the smooth model's rate written (the inverse, a1 = .. = a4)
    rho_pos: float  # elastic loss in tension / compression (informational)
    rho_neg: float

    def params(self, mode: int) -> BacklashParams:
        if mode == MODE_SIGN:  # Eq. 5.10: the same steady lambdas, switched by sgn(q_dot)
            return BacklashParams(MODE_SIGN, self.lambda_pos_mm, self.lambda_neg_mm)
        a = self.compensation_per_mm
        return BacklashParams(MODE_SMOOTH, self.lambda_pos_mm, self.lambda_neg_mm, a, a, a, a)


@dataclass
class SegmentFit:
    segment: int
    joints: list[JointFit]
    residual_um_rms: float  # Eq. 8.64 fit
    residual_sign_um_rms: float  # Eq. 5.10 fit
    samples: int
    data: Samples | None = field(default=None, repr=False)
    x: np.ndarray | None = field(default=None, repr=False)  # the fitted linear parameters


# ------------------------------------------------------------------ experiment --


def collect(motion: Motion, segment: int, cfg: BacklashConfig) -> Samples:
    """Run the strokes of one segment (its compensation must be off) and record."""
    r = pitch_radius_mm()
    amp = math.radians(cfg.amplitude_deg)
    rows_s, rows_y, rows_k = [], [], []
    directions, starts = [], []
    detector = FrozenDetector()
    saved_rate = motion.limits
    motion.limits = replace(motion.limits, bend_rate_rad_s=math.radians(cfg.bend_rate_deg_s))
    joints = slice(3 * segment, 3 * segment + 3)
    try:
        motion.move_to(motion.segment_target(segment, HALF_PI, 0.0))
        k_stroke = 0
        for e in range(3):
            plane = -BACKBONE_ANGLES[e]  # backbone e at cos = 1
            for n in range(cfg.strokes):
                side = plane if n % 2 == 0 else plane + math.pi
                target = motion.segment_target(
                    segment, HALF_PI - amp, math.remainder(side, 2 * math.pi)
                )
                start = motion.joint_positions_mm()[joints]
                s_from = unit_joints(motion.grids, motion.psi)[joints]
                s_to = unit_joints(motion.grids, target)[joints]
                path = motion.plan(target)
                fitted = n > 0

                def hook(_k: int, fitted: bool = fitted, stroke: int = k_stroke) -> None:
                    psi = validate(motion.tracker.read(), motion.now_s(), motion.limits.tracker)
                    if not fitted:
                        return
                    th, de = psi[2 * segment], psi[2 * segment + 1]
                    rows_s.append(motion.joint_positions_mm()[joints])
                    rows_y.append(r * np.cos(de + BACKBONE_ANGLES) * (th - HALF_PI))
                    rows_k.append(stroke)

                motion.stream(path, hook)
                m = motion.measure()
                detector.check(
                    segment,
                    bend_vector(target[2 * segment], target[2 * segment + 1]),
                    bend_vector(m.psi[2 * segment], m.psi[2 * segment + 1]),
                )
                if fitted:
                    directions.append(np.sign(s_to - s_from))
                    starts.append(start)
                    k_stroke += 1
        motion.move_to(motion.segment_target(segment, HALF_PI, 0.0))
    finally:
        motion.limits = saved_rate
    return Samples(
        segment,
        np.array(rows_s),
        np.array(rows_y),
        np.array(rows_k, dtype=int),
        np.array(directions),
        np.array(starts),
    )


# ------------------------------------------------------------------------- fit --

_NU = 15  # lambda+/- and rho+/- of 3 joints, stiffening of 3 joints


def _transition(
    a: tuple[float, float], span: np.ndarray, d: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 8.64's shape as the firmware reads it: progress over the span and the
    span-free term, for rates a = (a1, a2) (a2 = inf: a step)."""
    a1, a2 = a
    if math.isinf(a2):
        one = np.zeros_like(d)
        return np.where(d > 0, 1.0, 0.0) + one, one
    e1 = np.exp(-np.minimum(a1 * d, 50.0))
    e2 = np.exp(-np.minimum(a2 * d, 50.0))
    return 1.0 - e2, e1 - e2


def _lost_motion_basis(data: Samples, a: tuple[float, float]) -> np.ndarray:
    """(K, 3, 7): lost motion of each joint as coefficients of [l0+, l0-, l1+, l1-,
    l2+, l2-, 1] after each reversal, for transition rates a = (a1 = a3, a2 = a4):

        forward:  lost = c + L (1 - e^{-a2 d}) + (e^{-a1 d} - e^{-a2 d}),  L = lambda+ - c
        backward: lost = c - L (1 - e^{-a4 d}) - (e^{-a3 d} - e^{-a4 d}),  L = c + lambda-
    """
    k_n = len(data.stroke)
    out = np.zeros((k_n, 3, 7))
    one = np.zeros(7)
    one[6] = 1.0
    for b in range(3):
        pos, neg = np.zeros(7), np.zeros(7)
        pos[2 * b], neg[2 * b + 1] = 1.0, -1.0
        # Before the first fitted stroke the slack was taken up by the take-up
        # stroke, which ran the opposite way.
        c = neg.copy() if data.direction[0, b] > 0 else pos.copy()
        for s_i in range(len(data.direction)):
            idx = np.nonzero(data.stroke == s_i)[0]
            sign = data.direction[s_i, b]
            if sign == 0:
                out[idx, b] = c
                continue
            d = np.abs(data.s_mm[idx, b] - data.start_mm[s_i, b])
            prog, extra = _transition(a, np.zeros(1), d)
            goal = pos if sign > 0 else neg
            lost = c[None, :] + (goal - c)[None, :] * prog[:, None] + sign * extra[:, None] * one
            out[idx, b] = lost
            if len(idx):
                c = lost[-1]
    return out


def _design(data: Samples, a: tuple[float, float]) -> tuple[np.ndarray, np.ndarray]:
    """Projected rows (3 per sample) of the linear model for transition rates a."""
    basis = _lost_motion_basis(data, a)
    p = np.eye(3) - 1.0 / 3.0
    A = np.zeros((len(data.stroke), 3, _NU))
    A[:, :, :6] = basis[:, :, :6]
    # Elastic loss of the line, in terms of the measured travel y (what the
    # backbone's distal end did): tension and compression apart, and growing
    # with the bend (the segment stiffens, seed 5.2.1).
    phi2 = (data.y_mm**2).sum(axis=1) * (2.0 / 3.0) / pitch_radius_mm() ** 2
    for b in range(3):
        y_b = data.y_mm[:, b]
        A[:, b, 6 + 2 * b] = np.where(y_b >= 0, y_b, 0.0)
        A[:, b, 6 + 2 * b + 1] = np.where(y_b < 0, y_b, 0.0)
        A[:, b, 12 + b] = y_b * phi2
    g = data.s_mm - data.y_mm - basis[:, :, 6]
    return np.einsum("ij,kjn->kin", p, A), np.einsum("ij,kj->ki", p, g)


def _lstsq(PA: np.ndarray, Pg: np.ndarray) -> np.ndarray:
    """Least squares with sum_b (lambda_b+ - lambda_b-) = 0 (the unobservable mode)."""
    A, g = PA.reshape(-1, _NU), Pg.reshape(-1)
    con = np.zeros(_NU)
    con[[0, 2, 4]], con[[1, 3, 5]] = 1.0, -1.0
    M = np.vstack([A, 1e3 * math.sqrt(len(g)) * con])
    x, *_ = np.linalg.lstsq(M, np.append(g, 0.0), rcond=None)
    return x


def _distance_since_reversal(data: Samples) -> np.ndarray:
    return np.abs(data.s_mm - data.start_mm[data.stroke])


class StrokesTooShortError(UserError):
    """The strokes do not cross the backlash with room to spare."""

    def __init__(self, message: str, needed_travel_mm: float) -> None:
        super().__init__(message, ExitCode.FAILED)
        self.needed_travel_mm = needed_travel_mm


def _steady_fit(data: Samples) -> tuple[np.ndarray, float, np.ndarray]:
    """Eq. 5.10 on the samples where every joint has crossed its dead-zone.

    Crossing takes a nut travel of about the span lambda+ + lambda-; the window
    starts with the last 10 % of every stroke and is then set from the span
    itself (1.25 x), until it settles."""
    PA, Pg = _design(data, STEP)
    d = _distance_since_reversal(data)
    travel = np.array([np.max(d[data.stroke == k], axis=0) for k in range(len(data.direction))])
    need = 0.9 * travel.min(axis=0)
    x = np.zeros(_NU)
    for _ in range(6):
        steady = np.all(d >= need[None, :], axis=1)
        if steady.sum() < 20:
            break
        x = _lstsq(PA[steady], Pg[steady])
        span = np.array([max(x[2 * b] + x[2 * b + 1], 0.0) for b in range(3)])
        new_need = 1.25 * span
        if np.allclose(new_need, need, atol=1e-4):
            break
        need = new_need
    short = travel.min(axis=0) - need
    if steady.sum() < 20 or np.any(short < 0.2):
        b = int(np.argmin(short))
        raise StrokesTooShortError(
            f"segment {data.segment + 1}: the strokes move joint "
            f"{JOINT_NAMES[3 * data.segment + b]} "
            f"{travel.min(axis=0)[b] * 1e3:.0f} um, not enough past its backlash crossing "
            f"({need[b] * 1e3:.0f} um)",
            float(need.max() + 0.3),
        )
    res = np.einsum("kin,n->ki", PA[steady], x) - Pg[steady]
    return x, float(np.sqrt(np.mean(res**2))), steady


def _transition_residual(data: Samples, a: tuple[float, float], x: np.ndarray) -> float:
    PA, Pg = _design(data, a)
    res = np.einsum("kin,n->ki", PA, x) - Pg
    return float(np.sqrt(np.mean(res**2)))


def travel_to_fraction(a: tuple[float, float], span_mm: float, fraction: float) -> float:
    """Nut travel after a reversal until the fitted lost motion covers `fraction` of the span."""
    d = np.linspace(0.0, 20.0 * max(span_mm, 1e-3) + 5.0 / min(a), 20001)
    prog, extra = _transition(a, np.zeros(1), d)
    covered = (span_mm * prog + extra) / span_mm
    hit = np.nonzero(covered >= fraction)[0]
    return float(d[hit[0]]) if hit.size else math.inf


def compensation_rate(a: tuple[float, float], span_mm: float) -> float:
    """The compensation's rate (a1 = a2 of the smooth model) for a backlash whose
    fitted transition is a.

    When the lost motion builds up about as fast as the nut travels (90 % of
    the span within 1.5 spans of travel), the backbone stands still while the
    nut crosses a dead-zone: the inverse is a step (STEP_PER_MM). Otherwise the
    backbone follows part of the way (an elastic take-up) and the inverse of an
    exponential of rate a_e (63 % point) over a span L is again one, of rate
    a_e / (1 - a_e L)."""
    if span_mm <= 0:
        return STEP_PER_MM
    if travel_to_fraction(a, span_mm, 0.9) <= 1.5 * span_mm:
        return STEP_PER_MM
    a_e = 1.0 / travel_to_fraction(a, span_mm, 1.0 - math.exp(-1.0))
    if a_e * span_mm >= 1.0:
        return STEP_PER_MM
    return min(STEP_PER_MM, a_e / (1.0 - a_e * span_mm))


def fit(data: Samples, cfg: BacklashConfig) -> SegmentFit:
    """lambda+/- (and the elastic loss) from the steady parts of the strokes
    (Eq. 5.10, linear least squares), then the transition rate of Eq. 8.64 by a
    1-D search with those held (the model is linear in lambda, not in the rate):
    a1 = a2 (= a3 = a4), the clean exponential from the value at the reversal to
    lambda+ / -lambda-. The printed a1 != a2 adds a transient of (e^{-a1 d} -
    e^{-a2 d}) mm whose 1 mm scale is not a property of the joint; fitted on this
    plant it dips the wrong way before rising, so it is not used. One rate per
    segment, the same after either reversal."""
    if len(data.stroke) < 50:
        raise UserError(
            f"segment {data.segment + 1}: only {len(data.stroke)} samples to fit", ExitCode.FAILED
        )
    x, res_sign, _steady = _steady_fit(data)
    best, res = (math.inf, math.inf), math.inf
    for a in cfg.exponents_per_mm:
        r = _transition_residual(data, (float(a), float(a)), x)
        if r < res:
            best, res = (float(a), float(a)), r
    joints = []
    for b in range(3):
        j = 3 * data.segment + b
        lp, ln = float(x[2 * b]), float(x[2 * b + 1])
        for name, v in (("lambda+", lp), ("lambda-", ln)):
            if not 0.0 <= v <= 1.0:
                raise UserError(
                    f"joint {JOINT_NAMES[j]}: identified {name} = {v * 1e3:.1f} um is outside "
                    "0..1000 um: the backlash model does not fit this joint (fit residual "
                    f"{res_sign * 1e3:.1f} um rms); nothing written",
                    ExitCode.FAILED,
                )
        joints.append(
            JointFit(
                j,
                lp,
                ln,
                best,
                compensation_rate(best, lp + ln),
                float(x[6 + 2 * b]),
                float(x[6 + 2 * b + 1]),
            )
        )
    return SegmentFit(data.segment, joints, res * 1e3, res_sign * 1e3, len(data.stroke), data, x)


def identify(motion: Motion, segment: int, cfg: BacklashConfig) -> SegmentFit:
    """Collect and fit; strokes that turn out too short for the backlash are
    lengthened (up to the pi/6 edge of the workspace) and the segment is redone."""
    amp = cfg.amplitude_deg
    r = pitch_radius_mm()
    while True:
        try:
            return fit(collect(motion, segment, replace(cfg, amplitude_deg=amp)), cfg)
        except StrokesTooShortError as exc:
            # The shortest stroke is a backbone at |cos| = 1/2: r phi of travel.
            want = math.degrees(exc.needed_travel_mm / r) * 1.1
            if amp >= MAX_AMPLITUDE_DEG or want <= amp:
                raise
            amp = min(MAX_AMPLITUDE_DEG, want)


def run(motion: Motion, cfg: BacklashConfig, progress: Progress | None = None) -> list[SegmentFit]:
    """Identify every segment of cfg. The caller has switched their compensation off."""
    out = []
    for n, s in enumerate(cfg.segments):
        for j in range(3 * s, 3 * s + 3):
            if motion.backlash[j].mode != MODE_OFF:
                raise UserError(
                    f"joint {JOINT_NAMES[j]}: switch its compensation off before identifying",
                    ExitCode.USAGE,
                )
        if progress is not None:
            progress(n / len(cfg.segments), f"segment {s + 1}: reversals")
        out.append(identify(motion, s, cfg))
    if progress is not None:
        progress(1.0, "done")
    return out
