"""Master and camera sources behind a small interface, and scripted sources for tests.

* :class:`MasterSource`: ``read(now_s) -> MasterSample | None`` (None: no fresh sample,
  which the teleoperation loop treats as disengaged).
* :class:`CameraSource`: ``rotation(now_s) -> g0_R_c`` (3, 3), the camera orientation in
  {G0} (Eq. 5.11).

The UDP master stream is in :mod:`turbot.control.udp_master`.  The scripted masters here
generate master poses that Algorithm 3 maps onto a chosen slave path (they invert Eq. 5.12
-5.18 for the camera and scale they are given), so a test can ask for "a 10 mm circle in
{G0}" and get the master motion that produces it.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from .telemanipulation import C_R_MB, camera_rotation


def quaternion_to_rotation(q_wxyz: np.ndarray) -> np.ndarray:
    """Rotation matrix of a unit quaternion ``(w, x, y, z)`` (normalised here)."""
    w, x, y, z = (float(v) for v in q_wxyz)
    n = math.sqrt(w * w + x * x + y * y + z * z)
    if not n > 0.0:
        raise ValueError("zero quaternion")
    w, x, y, z = w / n, x / n, y / n, z / n
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def rotation_to_quaternion(R: np.ndarray) -> np.ndarray:
    """Unit quaternion ``(w, x, y, z)`` with ``w >= 0`` of a rotation matrix."""
    R = np.asarray(R, dtype=float)
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    if tr > 0.0:
        s = 2.0 * math.sqrt(tr + 1.0)
        q = [0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s]
    else:
        i = int(np.argmax([R[0, 0], R[1, 1], R[2, 2]]))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * math.sqrt(1.0 + R[i, i] - R[j, j] - R[k, k])
        q = [0.0] * 4
        q[0] = (R[k, j] - R[j, k]) / s
        q[1 + i] = 0.25 * s
        q[1 + j] = (R[j, i] + R[i, j]) / s
        q[1 + k] = (R[k, i] + R[i, k]) / s
    qa = np.array(q)
    return qa if qa[0] >= 0.0 else -qa


def axis_angle(axis: np.ndarray, angle_rad: float) -> np.ndarray:
    """Rotation of ``angle_rad`` about ``axis`` (Rodrigues)."""
    a = np.asarray(axis, dtype=float)
    a = a / np.linalg.norm(a)
    K = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
    return np.eye(3) + math.sin(angle_rad) * K + (1.0 - math.cos(angle_rad)) * (K @ K)


@dataclass(frozen=True)
class MasterSample:
    """One master reading: gripper pose in {M_b} and the clutch (closed gripper engages)."""

    seq: int
    t_s: float  # sender timestamp
    position_mm: np.ndarray  # (3,) in {M_b}
    quaternion_wxyz: np.ndarray  # (4,) orientation of {M_g} in {M_b}
    gripper_closed: bool  # section 5.2.2: closing the gripper engages telemanipulation
    gripper_angle_rad: float = 0.0  # informational (Omega.7 gripper)

    @property
    def rotation(self) -> np.ndarray:
        return quaternion_to_rotation(self.quaternion_wxyz)


class MasterSource(Protocol):
    """Anything that yields the latest master sample (UDP stream, script, replay)."""

    def read(self, now_s: float) -> MasterSample | None: ...


class CameraSource(Protocol):
    """Anything that yields ``g0_R_c``, the camera orientation in {G0}."""

    def rotation(self, now_s: float) -> np.ndarray: ...


@dataclass
class FixedCamera:
    """A camera whose orientation in {G0} is known and constant."""

    g0_R_c: np.ndarray = field(default_factory=lambda: np.eye(3))  # noqa: N815 (seed notation)

    def rotation(self, now_s: float) -> np.ndarray:
        return np.asarray(self.g0_R_c, dtype=float)


@dataclass
class TrackedCamera:
    """Eq. 5.11 from an optical tracker: marker rotations read by ``read_markers(now_s)``.

    ``read_markers`` returns ``(tb_R_g~, tb_R_c~)``; the two constant calibrations are
    ``g0_R_gm`` (resectoscope marker -> {G0}) and ``cm_R_c`` (camera -> camera marker).
    """

    read_markers: Callable[[float], tuple[np.ndarray, np.ndarray]]
    g0_R_gm: np.ndarray = field(default_factory=lambda: np.eye(3))  # noqa: N815
    cm_R_c: np.ndarray = field(default_factory=lambda: np.eye(3))  # noqa: N815

    def rotation(self, now_s: float) -> np.ndarray:
        tb_R_gm, tb_R_cm = self.read_markers(now_s)
        return camera_rotation(self.g0_R_gm, tb_R_gm, tb_R_cm, self.cm_R_c)


SlavePath = Callable[[float], tuple[np.ndarray, np.ndarray]]


class ScriptedMaster:
    """Master poses that make Algorithm 3 produce a given slave path.

    ``slave_path(t)`` returns ``(dp_s (3,), dR_s (3,3))``: the desired slave displacement
    and rotation, in {G0}, relative to the slave pose at engagement (both zero/identity at
    the engagement time, or the slave jumps).  The gripper closes at ``engage_at_s`` and
    opens at ``release_at_s``; before engagement the master rests at ``p_m0, R_m0``.
    """

    def __init__(
        self,
        slave_path: SlavePath,
        *,
        g0_R_c: np.ndarray | None = None,
        scale: float = 0.5,
        c_R_mb: np.ndarray = C_R_MB,
        engage_at_s: float = 0.0,
        release_at_s: float = math.inf,
        p_m0: np.ndarray | None = None,
        R_m0: np.ndarray | None = None,
    ) -> None:
        self.slave_path = slave_path
        self.g0_R_mb = (np.eye(3) if g0_R_c is None else np.asarray(g0_R_c)) @ c_R_mb
        self.scale = float(scale)
        self.engage_at_s = engage_at_s
        self.release_at_s = release_at_s
        self.p_m0 = np.zeros(3) if p_m0 is None else np.asarray(p_m0, dtype=float)
        self.R_m0 = np.eye(3) if R_m0 is None else np.asarray(R_m0, dtype=float)
        self._seq = 0

    def read(self, now_s: float) -> MasterSample:
        t_rel = max(0.0, now_s - self.engage_at_s)
        dp_s, dR_s = self.slave_path(t_rel)
        # Invert Eq. 5.12/5.14 (dp_s = alpha g0_R_mb dp_m) and Eq. 5.15/5.16.
        p_m = self.p_m0 + self.g0_R_mb.T @ np.asarray(dp_s) / self.scale
        R_m = self.g0_R_mb.T @ np.asarray(dR_s) @ self.g0_R_mb @ self.R_m0
        self._seq += 1
        closed = self.engage_at_s <= now_s < self.release_at_s
        return MasterSample(self._seq, now_s, p_m, rotation_to_quaternion(R_m), closed)


def _smoothstep(x: float) -> float:
    """0 -> 1 with zero slope at both ends (smooth start and stop of scripted motions)."""
    x = min(1.0, max(0.0, x))
    return x * x * (3.0 - 2.0 * x)


def circle_path(radius_mm: float = 5.0, period_s: float = 8.0, normal=(0.0, 0.0, 1.0)):
    """Circle through the engagement point, in the plane normal to ``normal`` ({G0})."""
    n = np.asarray(normal, dtype=float)
    n = n / np.linalg.norm(n)
    a = np.cross(n, [1.0, 0.0, 0.0])
    if np.linalg.norm(a) < 1e-6:
        a = np.cross(n, [0.0, 1.0, 0.0])
    a = a / np.linalg.norm(a)
    b = np.cross(n, a)

    def path(t: float) -> tuple[np.ndarray, np.ndarray]:
        ph = 2.0 * math.pi * t / period_s
        return radius_mm * ((math.cos(ph) - 1.0) * a + math.sin(ph) * b), np.eye(3)

    return path


def retroflexion_path(
    angle_rad: float = math.radians(120.0),
    duration_s: float = 6.0,
    axis=(1.0, 0.0, 0.0),
    advance_mm: float = 0.0,
):
    """Turn the tip axis by ``angle_rad`` about ``axis`` ({G0}) toward the bladder neck.

    With the default x axis the tip turns from +z (into the bladder) past 90 deg so that it
    points back toward the sheath, i.e. toward the bladder neck.  ``advance_mm`` moves the
    tip along +z meanwhile (room for the bend).
    """

    def path(t: float) -> tuple[np.ndarray, np.ndarray]:
        s = _smoothstep(t / duration_s)
        return np.array([0.0, 0.0, advance_mm * s]), axis_angle(np.asarray(axis), angle_rad * s)

    return path


def retraction_path(
    depth_mm: float = 60.0, duration_s: float = 12.0, dwell_s: float = 1.0, return_trip: bool = True
):
    """Pull the tip back along -z of {G0} by ``depth_mm`` (through cases I..IV), then return.

    Shape: smooth retraction over ``duration_s``, ``dwell_s`` still, and (``return_trip``)
    the same motion back out, exercising the re-initialisations of Algorithm 4.
    """

    def path(t: float) -> tuple[np.ndarray, np.ndarray]:
        if t <= duration_s:
            s = _smoothstep(t / duration_s)
        elif t <= duration_s + dwell_s or not return_trip:
            s = 1.0
        else:
            s = 1.0 - _smoothstep((t - duration_s - dwell_s) / duration_s)
        return np.array([0.0, 0.0, -depth_mm * s]), np.eye(3)

    return path
