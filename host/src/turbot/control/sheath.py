"""Sheath constraint cases of the resectoscope (seed Fig. 5.7, section 5.2.3.1).

Exact boundary convention (the firmware's sheath interlock implements the same rule):

* Segment i (1-based) has its base disk at ``z = q_ins + l_1 + ... + l_{i-1}`` on the
  sheath axis.  It is *constrained* (must be straight, ``theta_i = pi/2``) if and only if
  that base disk is strictly inside the sheath: ``q_ins < -(l_1 + ... + l_{i-1})``.  A base
  disk exactly on the sheath's distal face (equality) is free.
* The threshold is the negated sum of the preceding lengths, accumulated left to right
  (``-(l1)``, ``-(l1 + l2)``), compared with ``<`` in the same precision as q_ins.  No
  tolerance, no hysteresis.
* Hence the four cases of Fig. 5.7, ``case = 1 + number of constrained segments``:
  I ``q_ins >= 0``; II ``-l1 <= q_ins < 0``; III ``-l1-l2 <= q_ins < -l1``;
  IV ``q_ins < -l1-l2``.

A non-finite q_ins is refused with ValueError rather than mapped to a case.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from enum import IntEnum

from ..kinematics.geometry import DEFAULT_GEOMETRY


class SheathCase(IntEnum):
    """Constraint cases of Fig. 5.7 (value = 1 + number of constrained segments)."""

    I = 1  # noqa: E741 - the seed's roman numerals
    II = 2
    III = 3
    IV = 4


def _thresholds(lengths: Sequence[float]) -> tuple[float, float, float]:
    if len(lengths) != 3:
        raise ValueError(f"lengths must have 3 entries, got {len(lengths)}")
    l1, l2 = float(lengths[0]), float(lengths[1])
    return 0.0, -l1, -(l1 + l2)


def constrained_segments(
    q_ins: float, lengths: Sequence[float] = DEFAULT_GEOMETRY.lengths_mm
) -> tuple[bool, bool, bool]:
    """Which segments have their base disk strictly inside the sheath (must be straight)."""
    q = float(q_ins)
    if not math.isfinite(q):
        raise ValueError(f"q_ins must be finite, got {q_ins!r}")
    b1, b2, b3 = _thresholds(lengths)
    return (q < b1, q < b2, q < b3)


def sheath_case(q_ins: float, lengths: Sequence[float] = DEFAULT_GEOMETRY.lengths_mm) -> int:
    """Case I..IV (returned as 1..4) of Fig. 5.7 for insertion ``q_ins`` (mm)."""
    return 1 + sum(constrained_segments(q_ins, lengths))


def segment_boundaries(lengths: Sequence[float] = DEFAULT_GEOMETRY.lengths_mm) -> tuple[float, ...]:
    """q_ins at which segments 1, 2, 3 enter the sheath: ``(0, -l1, -(l1 + l2))``."""
    return _thresholds(lengths)
