"""The calibration procedures end to end, on a supervised unit (any bus) and a tracker.

Each procedure: checks the unit (homed, READY or ENABLED, the robot out of the
sheath), backs up the parameters it may change *before* changing anything,
runs, and writes only when everything succeeded. On any failure the unit's
parameters are left (or put back) as they were and the robot is brought back
to straight and READY when the unit still allows it.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from turbot import operations as ops
from turbot.calibration import backlash as bl
from turbot.calibration import evaluate as ev
from turbot.calibration import kappa as kp
from turbot.calibration import params_io
from turbot.calibration.compensator import MODE_OFF, BacklashParams
from turbot.calibration.jointmap import HALF_PI
from turbot.calibration.motion import Motion, MotionLimits
from turbot.calibration.tracker import Tracker, validate
from turbot.exitcodes import ExitCode, UserError
from turbot.profile import INSERTION_JOINT
from turbot.supervisor import Supervisor, UnitFault

Progress = Callable[[float, str], None]


def open_motion(sup: Supervisor, tracker: Tracker, limits: MotionLimits | None = None) -> Motion:
    """Read what the planner needs from the unit and check it can be calibrated."""
    state = sup.state_name()
    if state not in ("READY", "ENABLED"):
        raise UnitFault(f"the unit is {state}: home it first (`turbot home`)")
    # Reading ~500 parameters takes longer than the setpoint watchdog: READY
    # holds by itself.
    ops.ensure_ready(sup)
    grids = [params_io.read_grid(sup, s) for s in range(3)]
    backlash = [params_io.read_backlash(sup, j) for j in range(10)]
    q_ins = float(ops.joint_positions_mm(sup)[INSERTION_JOINT])
    if not math.isfinite(q_ins) or q_ins < 0.0:
        raise UserError(
            f"the insertion stage is at {q_ins:.3f} mm: calibrate with every segment out of "
            "the sheath (q_ins >= 0; `turbot jog` the insertion first)",
            ExitCode.USAGE,
        )
    lim = limits or MotionLimits()
    # The tracker must be there before anything moves.
    validate(tracker.read(), sup.clock.now(), lim.tracker)
    motion = Motion(sup, tracker, grids, backlash, q_ins, lim)
    return motion


def _coupled(segments: Sequence[int]) -> list[int]:
    """The segments to straighten (slack taken up) before measuring these:
    themselves, and segment 2 under segment 3 (its backbones run through it)."""
    out = set(segments)
    if 2 in out:
        out.add(1)
    return sorted(out)


def _park(motion: Motion) -> None:
    """Best effort after a failure (never raises): every segment straightened
    with its slack taken up (so every compensation transition is over before
    parameters are put back), then READY."""
    with contextlib.suppress(Exception):
        if motion.sup.state_name() == "ENABLED":
            for s in range(3):
                motion.straighten(s)
    with contextlib.suppress(Exception):
        ops.ensure_ready(motion.sup)


# ----------------------------------------------------------------------- kappa --


@dataclass
class KappaOutcome:
    segments: list[kp.SegmentKappa]
    backup_path: Path
    written: int
    saved: bool


def calibrate_kappa(
    sup: Supervisor,
    tracker: Tracker,
    cfg: kp.KappaConfig,
    backup_path: str | Path,
    progress: Progress | None = None,
    limits: MotionLimits | None = None,
    save: bool = True,
) -> KappaOutcome:
    motion = open_motion(sup, tracker, limits)
    names = [n for s in cfg.segments for n in params_io.kappa_names(s)]
    backup = params_io.read_values(sup, names)
    params_io.save_backup(backup_path, backup)
    try:
        ops.ensure_enabled(sup)
        for s in _coupled(cfg.segments):
            motion.straighten(s)
        results = kp.run(motion, cfg, progress)
        straight = motion.psi.copy()
        straight[0:6:2] = HALF_PI
        motion.move_to(straight)
    except BaseException:
        _park(motion)
        raise
    ops.ensure_ready(sup)
    written = 0
    try:
        for r in results:
            params_io.write_kappa(sup, r.segment, r.firmware_mm)
            written += r.firmware_mm.size
        if save:
            ops.save_params(sup)
    except BaseException:
        # A write that fails half-way must not leave a mixed grid in force.
        with contextlib.suppress(Exception):
            params_io.restore(sup, backup, save=False)
        raise
    return KappaOutcome(results, Path(backup_path), written, save)


# -------------------------------------------------------------------- backlash --


@dataclass
class BacklashOutcome:
    segments: list[bl.SegmentFit]
    written: dict[int, BacklashParams]
    backup_path: Path
    saved: bool

    def fit_residual_um(self) -> float:
        res = [s.residual_um_rms for s in self.segments]
        return float(np.sqrt(np.mean(np.square(res)))) if res else math.nan


def calibrate_backlash(
    sup: Supervisor,
    tracker: Tracker,
    cfg: bl.BacklashConfig,
    backup_path: str | Path,
    progress: Progress | None = None,
    limits: MotionLimits | None = None,
    save: bool = False,
) -> BacklashOutcome:
    motion = open_motion(sup, tracker, limits)
    joints = [j for s in cfg.segments for j in range(3 * s, 3 * s + 3)]
    old = {j: motion.backlash[j] for j in joints}
    backup = params_io.read_values(sup, [n for j in joints for n in params_io.backlash_names(j)])
    params_io.save_backup(backup_path, backup)
    changed = False
    fits: list[bl.SegmentFit] = []
    written: dict[int, BacklashParams] = {}
    try:
        # Segment by segment, each compensated before the next is identified:
        # segment 3's backbones run through segment 2, so segment 2 must truly
        # be straight (its slack taken up by its compensation) while segment 3
        # is measured.
        for n, seg in enumerate(cfg.segments):
            ops.ensure_ready(sup)
            for j in range(3 * seg, 3 * seg + 3):
                if motion.backlash[j].mode != MODE_OFF:
                    changed = True
                    params_io.write_backlash(sup, j, replace(motion.backlash[j], mode=MODE_OFF))
                    motion.backlash[j] = params_io.read_backlash(sup, j)
            ops.ensure_enabled(sup)
            if progress is not None:
                progress(n / len(cfg.segments), f"segment {seg + 1}: reversals")
            f = bl.identify(motion, seg, cfg)
            fits.append(f)
            ops.ensure_ready(sup)
            for jf in f.joints:
                p = jf.params(cfg.mode)
                changed = True
                params_io.write_backlash(sup, jf.joint, p)
                motion.backlash[jf.joint] = p
                written[jf.joint] = p
                motion.forget_history(jf.joint)
            ops.ensure_enabled(sup)
            motion.straighten(seg)
        if progress is not None:
            progress(1.0, "done")
        ops.ensure_ready(sup)
        if save:
            ops.save_params(sup)
    except BaseException:
        _park(motion)
        if changed:
            with contextlib.suppress(Exception):
                ops.ensure_ready(sup)
                for j in joints:
                    params_io.write_backlash(sup, j, old[j])
        raise
    return BacklashOutcome(fits, written, Path(backup_path), save)


# -------------------------------------------------------------------- evaluate --


def evaluate(
    sup: Supervisor,
    tracker: Tracker,
    segments: Sequence[int],
    thetas_deg: Sequence[float],
    deltas_deg: Sequence[float],
    progress: Progress | None = None,
    limits: MotionLimits | None = None,
) -> list[ev.SegmentErrors]:
    motion = open_motion(sup, tracker, limits)
    try:
        ops.ensure_enabled(sup)
        for s in _coupled(segments):
            motion.straighten(s)
        out = ev.measure(motion, segments, thetas_deg, deltas_deg, progress)
    except BaseException:
        _park(motion)
        raise
    _park(motion)
    return out


def restore(sup: Supervisor, path: str | Path) -> int:
    values = params_io.load_backup(path)
    return params_io.restore(sup, values, save=True)
