"""Eye-to-hand telemanipulation: desired slave pose from the master (seed Algorithms 3, 4).

Algorithm 3 (Eq. 5.11-5.18): the master's motion relative to its pose at engagement,
expressed in its base {M_b}, is re-expressed in the camera frame {C} through the fixed
``c_R_mb`` of Eq. 5.13 and then in {G0} through the tracked ``g0_R_c`` (Eq. 5.11), so that
moving the hand "to the right on the screen" moves the tip to the right in the image.
Translations are scaled by ``alpha``; rotations are mapped by similarity (Eq. 5.16).

Algorithm 4 (section 5.2.3.2): re-initialisation on sheath-case transitions so that the
desired twist does not jump when the task is promoted:

* III -> II (segment 2 leaves the sheath, 3-DoF position task promoted to 5-DoF): the
  orientation references are reset to the current master and slave rotations;
* IV -> III (segment 3 leaves, v_z task promoted to 3-DoF position): the position
  references are reset to the current master and slave positions.

Reading of Algorithm 4: its ``else`` branch restores the *engage* poses every iteration,
which taken literally would undo a reset on the next iteration.  The reset is therefore
applied to the stored engage poses themselves (re-anchoring), which is what makes the
transition smooth and keeps it so.  ``q_ins(k - n)`` is the case ``lag_steps`` iterations
earlier (default 1).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

#: Eq. 5.13: rotation of the master base {M_b} relative to the camera {C}.
C_R_MB = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])


def camera_rotation(
    g0_R_gm: np.ndarray, tb_R_gm: np.ndarray, tb_R_cm: np.ndarray, cm_R_c: np.ndarray
) -> np.ndarray:
    """Eq. 5.11: ``g0_R_c = g0_R_g~ tb_R_g~^T tb_R_c~ c~_R_c`` from the optical markers."""
    return g0_R_gm @ tb_R_gm.T @ tb_R_cm @ cm_R_c


@dataclass
class _Anchor:
    p_m: np.ndarray
    R_m: np.ndarray
    p_s: np.ndarray
    R_s: np.ndarray


class EyeToHandMapper:
    """Master pose -> desired slave pose with engagement and Algorithm 4 re-anchoring."""

    def __init__(
        self,
        *,
        scale: float = 0.5,
        c_R_mb: np.ndarray = C_R_MB,
        lag_steps: int = 1,
        reinitialise: bool = True,
    ) -> None:
        if not scale > 0.0:
            raise ValueError(f"scale must be > 0, got {scale}")
        if lag_steps < 1:
            raise ValueError("lag_steps must be >= 1")
        self.scale = float(scale)
        self.reinitialise = reinitialise  # False: Algorithm 4 off (for comparisons)
        self.c_R_mb = np.asarray(c_R_mb, dtype=float)
        self._anchor: _Anchor | None = None
        self._cases: deque[int] = deque(maxlen=lag_steps + 1)
        self.last_reinit: str | None = None

    @property
    def engaged(self) -> bool:
        return self._anchor is not None

    def disengage(self) -> None:
        self._anchor = None

    def update(
        self,
        p_m: np.ndarray,
        R_m: np.ndarray,
        engaged: bool,
        g0_R_c: np.ndarray,
        p_s: np.ndarray,
        R_s: np.ndarray,
        case: int,
    ) -> tuple[np.ndarray, np.ndarray] | None:
        """Desired slave pose ``(p_s_des, R_s_des)`` in {G0}, or None when disengaged.

        ``p_m, R_m``: current master gripper pose in {M_b}; ``p_s, R_s``: current slave
        pose in {G0}; ``case``: current sheath case.  Closing the gripper (``engaged``
        rising) stores the initial poses (section 5.2.2).
        """
        self._cases.append(int(case))
        self.last_reinit = None
        if not engaged:
            self._anchor = None
            return None
        p_m = np.asarray(p_m, dtype=float)
        R_m = np.asarray(R_m, dtype=float)
        if self._anchor is None:
            self._anchor = _Anchor(p_m.copy(), R_m.copy(), np.array(p_s), np.array(R_s))
        elif self.reinitialise and len(self._cases) == self._cases.maxlen:
            before, now = self._cases[0], self._cases[-1]
            a = self._anchor
            if now == 2 and before == 3:  # Algorithm 4 lines 1-5
                a.R_m, a.R_s = R_m.copy(), np.array(R_s)
                self.last_reinit = "III->II: orientations re-initialised"
            elif now == 3 and before == 4:  # Algorithm 4 lines 6-10
                a.p_m, a.p_s = p_m.copy(), np.array(p_s)
                self.last_reinit = "IV->III: positions re-initialised"
        a = self._anchor
        # Algorithm 3.
        g0_R_mb = g0_R_c @ self.c_R_mb  # Eq. 5.17
        dp_c = self.c_R_mb @ (p_m - a.p_m)  # Eq. 5.12
        p_des = a.p_s + self.scale * (g0_R_c @ dp_c)  # Eq. 5.14
        dR_m = R_m @ a.R_m.T  # Eq. 5.15
        dR_s = g0_R_mb @ dR_m @ g0_R_mb.T  # Eq. 5.16
        return p_des, dR_s @ a.R_s  # Eq. 5.18
