"""Master pose stream over UDP (seed section 5.2: haptic master at 125 Hz over UDP).

Packet format, version 1: one datagram per sample, 88 bytes, little-endian, no padding
(``struct`` format ``"<4sHHId3d4ddI"``)::

    offset size type      field
    0      4    char[4]   magic, b"TBMS" ("TURBot master sample")
    4      2    uint16    version, 1
    6      2    uint16    flags: bit 0 = gripper closed (clutch engaged); other bits 0
    8      4    uint32    sequence number, +1 per sample, wraps at 2**32
    12     8    float64   sender timestamp, s (sender's monotonic clock)
    20     24   float64*3 gripper position in the master base {M_b}, mm (x, y, z)
    44     32   float64*4 gripper orientation in {M_b}, unit quaternion (w, x, y, z)
    76     8    float64   gripper opening angle, rad (informational)
    84     4    uint32    CRC-32 (IEEE 802.3, zlib.crc32) of bytes 0..83

Bytes 0..11 and the CRC are the framing this stream shares with the tracker's
(:mod:`turbot.udp_packet`).  A datagram is rejected with a ValueError naming the reason,
and the source's state is left unchanged, when: its length is not 88; the magic or version
differ; the CRC does not match; reserved flag bits are set; a number is not finite; the
quaternion norm is off 1 by more than 1e-3.  A valid sample whose sequence number is not
newer than the last accepted one (serial-number arithmetic, so wrap-around is fine) is a
duplicate or was reordered: it is dropped and counted, not an error.  A sample older than
``timeout_s`` (receive time, local clock) is stale: :meth:`UdpMasterSource.read` then
returns None and the teleoperation loop disengages.
"""

from __future__ import annotations

import math
import socket
import time
from collections.abc import Callable

import numpy as np

from turbot.udp_packet import PacketFormat, seq_newer

from .sources import MasterSample

MAGIC = b"TBMS"
VERSION = 1
FLAG_GRIPPER_CLOSED = 0x0001
# After the shared header: sender time, position (3), quaternion (4), gripper angle.
FORMAT = PacketFormat("master packet", MAGIC, VERSION, FLAG_GRIPPER_CLOSED, "d3d4dd")
PACKET_SIZE = FORMAT.size  # 88
DEFAULT_PORT = 5125
STREAM_RATE_HZ = 125.0


def pack_master_packet(sample: MasterSample) -> bytes:
    """Encode a sample (what a master-side sender does)."""
    return FORMAT.pack(
        FLAG_GRIPPER_CLOSED if sample.gripper_closed else 0,
        sample.seq,
        float(sample.t_s),
        *(float(x) for x in sample.position_mm),
        *(float(x) for x in sample.quaternion_wxyz),
        float(sample.gripper_angle_rad),
    )


def parse_master_packet(data: bytes) -> MasterSample:
    """Decode and validate one datagram (format in the module docstring)."""
    flags, seq, numbers = FORMAT.unpack(data)
    if not all(math.isfinite(x) for x in numbers):
        raise ValueError("master packet: non-finite number")
    t_s, pos, quat, angle = numbers[0], np.array(numbers[1:4]), np.array(numbers[4:8]), numbers[8]
    norm = float(np.linalg.norm(quat))
    if abs(norm - 1.0) > 1e-3:
        raise ValueError(f"master packet: quaternion norm {norm:.6f} is not 1")
    return MasterSample(
        seq=seq,
        t_s=t_s,
        position_mm=pos,
        quaternion_wxyz=quat / norm,
        gripper_closed=bool(flags & FLAG_GRIPPER_CLOSED),
        gripper_angle_rad=angle,
    )


class UdpMasterSource:
    """:class:`~turbot.control.sources.MasterSource` fed by the UDP stream.

    ``read(now_s)`` drains the socket without blocking and returns the newest valid
    sample if it arrived within ``timeout_s`` on ``clock`` (the argument ``now_s`` is the
    loop's time and is not compared with receive times, which use ``clock``).  Pass
    ``bind=None`` to use :meth:`feed` only (tests, replays).
    """

    def __init__(
        self,
        bind: tuple[str, int] | None = ("127.0.0.1", DEFAULT_PORT),
        *,
        timeout_s: float = 0.1,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.timeout_s = float(timeout_s)
        self.clock = clock
        self.latest: MasterSample | None = None
        self.latest_rx_s = -math.inf
        self.accepted = 0
        self.rejected = 0
        self.dropped_old = 0
        self.last_error: str | None = None
        self._sock: socket.socket | None = None
        if bind is not None:
            s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            s.setblocking(False)
            s.bind(bind)
            self._sock = s

    @property
    def address(self) -> tuple[str, int] | None:
        return None if self._sock is None else self._sock.getsockname()

    def feed(self, datagram: bytes, rx_time_s: float | None = None) -> MasterSample | None:
        """Accept one datagram; ValueError (state unchanged) if malformed.

        Returns the sample if it became the latest, None if it was not newer.
        """
        sample = parse_master_packet(datagram)
        if self.latest is not None and not seq_newer(sample.seq, self.latest.seq):
            self.dropped_old += 1
            return None
        self.latest = sample
        self.latest_rx_s = self.clock() if rx_time_s is None else rx_time_s
        self.accepted += 1
        return sample

    def poll(self) -> int:
        """Drain pending datagrams; malformed ones are counted in ``rejected``."""
        if self._sock is None:
            return 0
        n = 0
        while True:
            try:
                data = self._sock.recv(2048)
            except (BlockingIOError, InterruptedError):
                return n
            n += 1
            try:
                self.feed(data)
            except ValueError as exc:
                self.rejected += 1
                self.last_error = str(exc)

    def read(self, now_s: float) -> MasterSample | None:
        self.poll()
        if self.latest is None or self.clock() - self.latest_rx_s > self.timeout_s:
            return None
        return self.latest

    def close(self) -> None:
        if self._sock is not None:
            self._sock.close()
            self._sock = None

    def __enter__(self) -> UdpMasterSource:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
