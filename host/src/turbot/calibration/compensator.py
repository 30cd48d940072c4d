"""The unit's backlash compensation (firmware/core/backlash.h), replicated on the host.

The host needs it to plan motions the unit can follow: the compensation adds
an offset to each joint's command that changes by up to lambda+ + lambda-
across a reversal. With the sign model (mode 1) the model's change is a step
in one tick; with the smooth model (mode 2) it happens over 1/a mm of commanded
travel. The unit applies the model's offset through a rate and acceleration
limiter (backlash.h, BacklashSlew: the speed the motion leaves under the
joint's limit, the joint's acceleration), so it never trips OVERSPEED on it;
the planner (:mod:`turbot.calibration.motion`) still slows a joint down after
its reversals until the transition is over (nut speed budget), and every
measurement is taken at rest, when the limiter has landed on the model's
offset exactly: there the unit's offset is this replica's.

The model, as the firmware implements it (our reading of Eq. 8.64, see
backlash.h): after a reversal at commanded s_c with offset lambda_c in force,
at distance d = |s - s_c|,

    forward:  offset = lambda_c + [L + e^{-a1 d} - (1 + L) e^{-a2 d}],  L = lambda+ - lambda_c
    backward: offset = lambda_c - [L + e^{-a3 d} - (1 + L) e^{-a4 d}],  L = lambda_c + lambda-
"""

from __future__ import annotations

import math
from dataclasses import dataclass

MODE_OFF, MODE_SIGN, MODE_SMOOTH = 0, 1, 2
REST_VELOCITY_MM_S = 1e-6  # the firmware's "at rest" threshold
REVERSAL_DUST_MM = 1e-6  # the firmware's position step that counts as motion
PARAM_FAMILIES = (
    "backlash_mode",
    "backlash_lambda_pos_mm",
    "backlash_lambda_neg_mm",
    "backlash_a1_per_mm",
    "backlash_a2_per_mm",
    "backlash_a3_per_mm",
    "backlash_a4_per_mm",
)


@dataclass(frozen=True)
class BacklashParams:
    mode: int = MODE_OFF
    lambda_pos_mm: float = 0.0
    lambda_neg_mm: float = 0.0
    a1_per_mm: float = 300.0
    a2_per_mm: float = 300.0
    a3_per_mm: float = 300.0
    a4_per_mm: float = 300.0

    def values(self) -> tuple[float, ...]:
        """In the order of PARAM_FAMILIES."""
        return (
            float(self.mode),
            self.lambda_pos_mm,
            self.lambda_neg_mm,
            self.a1_per_mm,
            self.a2_per_mm,
            self.a3_per_mm,
            self.a4_per_mm,
        )

    @classmethod
    def from_values(cls, values: tuple[float, ...] | list[float]) -> BacklashParams:
        m, lp, ln, a1, a2, a3, a4 = (float(v) for v in values)
        return cls(round(m), lp, ln, a1, a2, a3, a4)

    @property
    def span_mm(self) -> float:
        """The largest change of offset across one reversal."""
        return 0.0 if self.mode == MODE_OFF else self.lambda_pos_mm + self.lambda_neg_mm


def _decay(x: float) -> float:
    return 0.0 if x > 20.0 else math.exp(-x)


@dataclass
class Compensator:
    """One joint's compensator state, stepped like the firmware's."""

    direction: int = 0
    reversal_mm: float = 0.0
    offset_at_reversal_mm: float = 0.0
    previous_s_mm: float = 0.0
    primed: bool = False
    offset_mm: float = 0.0

    def copy(self) -> Compensator:
        return Compensator(
            self.direction,
            self.reversal_mm,
            self.offset_at_reversal_mm,
            self.previous_s_mm,
            self.primed,
            self.offset_mm,
        )

    def update(self, p: BacklashParams, s_mm: float, s_dot_mm_s: float) -> float:
        # As the firmware: the position must move that way by more than float
        # dust too (the shaper's landing can pass the target by an ulp and
        # step back).
        ds = s_mm - self.previous_s_mm if self.primed else 0.0
        moving = 0
        if s_dot_mm_s > REST_VELOCITY_MM_S and (not self.primed or ds > REVERSAL_DUST_MM):
            moving = 1
        elif s_dot_mm_s < -REST_VELOCITY_MM_S and (not self.primed or ds < -REVERSAL_DUST_MM):
            moving = -1
        if moving != 0 and moving != self.direction:
            self.direction = moving
            self.reversal_mm = self.previous_s_mm if self.primed else s_mm
            self.offset_at_reversal_mm = self.offset_mm
        offset = 0.0
        if p.mode == MODE_SIGN:
            if self.direction > 0:
                offset = p.lambda_pos_mm
            elif self.direction < 0:
                offset = -p.lambda_neg_mm
        elif p.mode == MODE_SMOOTH and self.direction != 0:
            d = abs(s_mm - self.reversal_mm)
            c = self.offset_at_reversal_mm
            if self.direction > 0:
                span = p.lambda_pos_mm - c
                offset = c + (
                    span + _decay(p.a1_per_mm * d) - (1.0 + span) * _decay(p.a2_per_mm * d)
                )
            else:
                span = c + p.lambda_neg_mm
                offset = c - (
                    span + _decay(p.a3_per_mm * d) - (1.0 + span) * _decay(p.a4_per_mm * d)
                )
        self.offset_mm = offset
        self.previous_s_mm = s_mm
        self.primed = True
        return offset

    def assume_worst(self, p: BacklashParams, s_mm: float, next_direction: int) -> None:
        """Unknown history: assume the next motion is a full reversal."""
        self.direction = -next_direction
        self.previous_s_mm = s_mm
        self.primed = True
        self.offset_mm = -p.lambda_neg_mm if next_direction > 0 else p.lambda_pos_mm
        if p.mode == MODE_OFF:
            self.offset_mm = 0.0
