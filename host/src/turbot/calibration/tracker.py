"""Configuration trackers: what measures the robot's true bend (seed 5.2.1, Fig. 5.3).

One narrow interface, :class:`Tracker`: ``read()`` returns the latest
:class:`TrackerSample` (the measured [theta1, delta1, theta2, delta2, theta3,
delta3] and when it was taken, on the calibration clock) or None when the
tracker has no fix. The calibration never trusts a sample it did not check:
:func:`validate` rejects a sample that is not finite, out of range or stale
with a :class:`TrackerError` naming the reason, and
:class:`FrozenDetector` rejects a tracker whose readings stop following the
robot. Implementations:

- :class:`SilTracker`: the plant's truth in the lockstep SIL (the "magnetic
  tracker" of the seed, noise-free).
- :class:`UdpTracker`: a real tracker's stream, one datagram per sample (format
  below), for a live unit.
- Test doubles: :class:`NoFixTracker`, :class:`NanTracker`,
  :class:`OutOfRangeTracker`, :class:`FrozenTracker`, :class:`StaleTracker`.

UDP packet, version 1: one datagram per sample, 80 bytes, little-endian, no padding
(``struct`` format ``"<4sHHId6dI"``)::

    offset size type      field
    0      4    char[4]   magic, b"TBTK" ("TURBot tracker")
    4      2    uint16    version, 1
    6      2    uint16    flags: bit 0 = fix valid (0: the tracker lost the sensors); others 0
    8      4    uint32    sequence number, +1 per sample, wraps at 2**32
    12     8    float64   sender timestamp, s (sender's monotonic clock; informational)
    20     48   float64*6 theta1, delta1, theta2, delta2, theta3, delta3, rad
    68     8    reserved (zero)
    76     4    uint32    CRC-32 (IEEE 802.3, zlib.crc32) of bytes 0..75

Bytes 0..11 and the CRC are the framing this stream shares with the
teleoperation master's (:mod:`turbot.udp_packet`). A datagram that is
malformed (length, magic, version, CRC, reserved bits) is dropped and counted;
its sequence number is not trusted. Freshness is judged on the receive time
(the local clock), not on the sender's timestamp.
"""

from __future__ import annotations

import math
import socket
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from turbot.exitcodes import ExitCode, UserError
from turbot.udp_packet import PacketFormat, seq_newer

HALF_PI = 0.5 * math.pi
NAMES = ("theta1", "delta1", "theta2", "delta2", "theta3", "delta3")


class TrackerError(UserError):
    """The tracker gave nothing usable; the message says what and when."""

    def __init__(self, message: str) -> None:
        super().__init__(message, ExitCode.FAILED)


@dataclass(frozen=True)
class TrackerSample:
    t_s: float  # when it was measured, on the calibration clock
    psi: np.ndarray  # (6,) theta1, delta1, theta2, delta2, theta3, delta3 [rad]
    seq: int = -1  # source sequence number when it has one


class Tracker(Protocol):
    def read(self) -> TrackerSample | None:
        """The latest sample, or None without a fix."""
        ...


@dataclass(frozen=True)
class Limits:
    """What a believable reading is."""

    # theta is a bend from straight (pi/2): the segments bend at most 90 deg
    # (theta >= 0) and never "past straight" by more than a tracker's noise.
    theta_min_rad: float = 0.0
    theta_max_rad: float = HALF_PI + math.radians(5.0)
    delta_abs_max_rad: float = math.pi + 1e-6
    max_age_s: float = 0.1  # 10 periods of a 100 Hz tracker


def validate(sample: TrackerSample | None, now_s: float, limits: Limits = Limits()) -> np.ndarray:
    """The sample's psi if it is usable now; TrackerError otherwise."""
    if sample is None:
        raise TrackerError("the tracker has no fix (no reading)")
    psi = np.asarray(sample.psi, dtype=float)
    if psi.shape != (6,):
        raise TrackerError(f"the tracker sent {psi.size} values, 6 are needed")
    bad = [NAMES[i] for i in range(6) if not math.isfinite(psi[i])]
    if bad:
        raise TrackerError(f"the tracker reading is not a number ({', '.join(bad)})")
    for s in range(3):
        th, de = psi[2 * s], psi[2 * s + 1]
        if not limits.theta_min_rad <= th <= limits.theta_max_rad:
            raise TrackerError(
                f"the tracker reading is out of range: theta{s + 1} = {th:.4g} rad "
                f"(a bend needs {limits.theta_min_rad:.3g} .. {limits.theta_max_rad:.3g})"
            )
        if abs(de) > limits.delta_abs_max_rad:
            raise TrackerError(
                f"the tracker reading is out of range: delta{s + 1} = {de:.4g} rad (|delta| <= pi)"
            )
    age = now_s - sample.t_s
    if not math.isfinite(age) or age > limits.max_age_s:
        raise TrackerError(
            f"the tracker reading is stale: {age * 1e3:.0f} ms old (limit "
            f"{limits.max_age_s * 1e3:.0f} ms)"
        )
    return psi


def bend_vector(theta_rad: float, delta_rad: float) -> np.ndarray:
    """(phi cos delta, phi sin delta): continuous through straight, unlike (theta, delta)."""
    phi = HALF_PI - theta_rad
    return np.array([phi * math.cos(delta_rad), phi * math.sin(delta_rad)])


class FrozenDetector:
    """A tracker that stops following the robot: its bend does not move when the
    commanded bend moved. Fed once per measurement with both."""

    def __init__(self, min_commanded_rad: float = math.radians(2.0), ratio: float = 0.05) -> None:
        self.min_commanded_rad = min_commanded_rad
        self.ratio = ratio
        self._last: tuple[np.ndarray, np.ndarray] | None = None

    def check(self, segment: int, commanded: np.ndarray, measured: np.ndarray) -> None:
        """commanded/measured: bend vectors of the segment (see bend_vector)."""
        if self._last is not None:
            dc = float(np.linalg.norm(commanded - self._last[0]))
            dm = float(np.linalg.norm(measured - self._last[1]))
            if dc >= self.min_commanded_rad and dm < self.ratio * dc:
                raise TrackerError(
                    f"the tracker looks frozen: segment {segment + 1} was commanded "
                    f"{math.degrees(dc):.1f} deg of bend and its reading moved "
                    f"{math.degrees(dm):.3f} deg"
                )
        self._last = (commanded.copy(), measured.copy())

    def reset(self) -> None:
        self._last = None


# --------------------------------------------------------------------- SIL ---


class SilTracker:
    """The SIL plant's true configuration, stamped with the SIL clock."""

    def __init__(self, unit) -> None:  # turbot.sil.SilUnit
        self.unit = unit

    def read(self) -> TrackerSample | None:
        psi = self.unit.true_configuration()
        return TrackerSample(self.unit.time_s, np.asarray(psi[:6], dtype=float), self.unit.ticks)


# --------------------------------------------------------------------- UDP ---

MAGIC = b"TBTK"
VERSION = 1
FLAG_FIX = 0x0001
# After the shared header: sender time, psi (6), 8 reserved bytes.
FORMAT = PacketFormat("tracker packet", MAGIC, VERSION, FLAG_FIX, "d6d8x")
PACKET_SIZE = FORMAT.size  # 80
DEFAULT_PORT = 5126


def pack_tracker_packet(seq: int, t_s: float, psi: np.ndarray, fix: bool = True) -> bytes:
    return FORMAT.pack(FLAG_FIX if fix else 0, seq, float(t_s), *map(float, psi))


def unpack_tracker_packet(data: bytes) -> tuple[int, float, np.ndarray, bool]:
    """(seq, sender time, psi, fix); ValueError naming what is wrong."""
    flags, seq, (t_s, *psi) = FORMAT.unpack(data)
    return seq, t_s, np.array(psi, dtype=float), bool(flags & FLAG_FIX)


class UdpTracker:
    """Receives tracker packets on a UDP port; samples are stamped on arrival.

    A receive thread takes every datagram as it arrives, so a sample's stamp
    is its arrival time even when the calibration does not read for a while
    (a socket left unread would fill up and drop the *newest* datagrams).
    ``clock`` is the calibration's clock (time.monotonic for a live unit).
    A packet whose sequence number is not newer than the last accepted one
    (serial-number arithmetic) is dropped as a duplicate/reordered one.
    """

    def __init__(
        self,
        port: int = DEFAULT_PORT,
        host: str = "0.0.0.0",
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.clock = clock
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind((host, port))
        self.sock.settimeout(0.05)
        self.port = self.sock.getsockname()[1]
        self._lock = threading.Lock()
        self._latest: TrackerSample | None = None
        self._last_seq: int | None = None
        self.rejected = 0
        self.dropped = 0
        self.no_fix = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="turbot-tracker", daemon=True)
        self._thread.start()

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=1.0)
        self.sock.close()

    def __enter__(self) -> UdpTracker:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                data = self.sock.recv(2048)
            except (TimeoutError, InterruptedError):
                continue
            except OSError:
                return
            self.accept(data, self.clock())

    def accept(self, data: bytes, now: float) -> None:
        """One datagram received at `now` (the receive thread's work)."""
        try:
            seq, _t, psi, fix = unpack_tracker_packet(data)
        except ValueError:
            with self._lock:
                self.rejected += 1
            return
        with self._lock:
            if self._last_seq is not None and not seq_newer(seq, self._last_seq):
                self.dropped += 1
                return
            self._last_seq = seq
            if not fix:
                self.no_fix += 1
                self._latest = None
                return
            self._latest = TrackerSample(now, psi, seq)

    def read(self) -> TrackerSample | None:
        with self._lock:
            return self._latest


# ------------------------------------------------------------ test doubles ---


class NoFixTracker:
    """Never has a fix."""

    def read(self) -> TrackerSample | None:
        return None


class _Wrapping:
    def __init__(self, inner: Tracker, after: int = 0) -> None:
        self.inner = inner
        self.after = after  # good readings before it goes bad
        self.count = 0

    def _good(self) -> TrackerSample | None:
        self.count += 1
        return self.inner.read()


class NanTracker(_Wrapping):
    """Good readings, then NaN in theta of every segment."""

    def read(self) -> TrackerSample | None:
        s = self._good()
        if s is None or self.count <= self.after:
            return s
        psi = s.psi.copy()
        psi[0::2] = math.nan
        return TrackerSample(s.t_s, psi, s.seq)


class OutOfRangeTracker(_Wrapping):
    """Good readings, then a theta no segment can have (a mixed-up sensor)."""

    def read(self) -> TrackerSample | None:
        s = self._good()
        if s is None or self.count <= self.after:
            return s
        psi = s.psi.copy()
        psi[0::2] = 4.0
        return TrackerSample(s.t_s, psi, s.seq)


class FrozenTracker(_Wrapping):
    """Good readings, then the same values forever (with fresh timestamps)."""

    def __init__(self, inner: Tracker, after: int = 0) -> None:
        super().__init__(inner, after)
        self._frozen: np.ndarray | None = None

    def read(self) -> TrackerSample | None:
        s = self._good()
        if s is None:
            return s
        if self.count <= max(self.after, 1):
            self._frozen = s.psi.copy()
            return s
        assert self._frozen is not None
        return TrackerSample(s.t_s, self._frozen.copy(), s.seq)


class StaleTracker(_Wrapping):
    """Good readings, then the last one again with its old timestamp."""

    def __init__(self, inner: Tracker, after: int = 0) -> None:
        super().__init__(inner, after)
        self._last: TrackerSample | None = None

    def read(self) -> TrackerSample | None:
        s = self._good()
        if self.count <= max(self.after, 1) or self._last is None:
            self._last = s
            return s
        return self._last
