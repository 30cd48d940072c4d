"""CRC-32 framed UDP datagrams: the framing the teleoperation master stream
(:mod:`turbot.control.udp_master`) and the tracker stream
(:mod:`turbot.calibration.tracker`) share.

One datagram per sample, one little-endian struct without padding: a 12-byte
header, the stream's own fields, then a CRC-32 over everything before it::

    offset size type      field
    0      4    char[4]   magic: names the stream
    4      2    uint16    version of the stream's layout
    6      2    uint16    flags: the stream defines some bits; the others must be 0
    8      4    uint32    sequence number, +1 per sample, wraps at 2**32
    12     n    ...       the stream's fields (documented with the stream)
    12+n   4    uint32    CRC-32 (IEEE 802.3, zlib.crc32) of bytes 0 .. 11+n

Each stream documents its whole layout (offsets of its fields) in its own
module; this one only checks the frame. A malformed datagram raises a
ValueError that names the stream and what is wrong, in this order: length,
magic, version, CRC, reserved flag bits (the header's identity first, so that
a datagram of another stream or version is named as such rather than as a
bad CRC; the flags only once the bytes are known to be the sender's).
"""

from __future__ import annotations

import struct
import zlib
from dataclasses import dataclass, field

_HEADER = "<4sHHI"  # magic, version, flags, sequence number
_CRC = struct.Struct("<I")


def crc32(data: bytes) -> int:
    """CRC-32 (IEEE 802.3) as an unsigned 32-bit number."""
    return zlib.crc32(data) & 0xFFFFFFFF


def seq_newer(seq: int, last: int) -> bool:
    """Serial-number comparison (RFC 1982) on 32 bits: seq came after last
    (wrap-around is fine; equal or up to 2**31 behind is a duplicate or a
    reordered datagram)."""
    diff = (seq - last) & 0xFFFFFFFF
    return 0 < diff < 0x80000000


@dataclass(frozen=True)
class PacketFormat:
    """One stream's framing: its identity and the struct format of its fields."""

    name: str  # begins every error message, e.g. "master packet"
    magic: bytes  # 4 bytes
    version: int
    flag_bits: int  # the flags the stream defines; any other bit set is an error
    fields: str  # struct format of the fields after the header (no byte order)
    _body: struct.Struct = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if len(self.magic) != 4:
            raise ValueError(f"{self.name}: the magic is 4 bytes, not {len(self.magic)}")
        object.__setattr__(self, "_body", struct.Struct(_HEADER + self.fields))

    @property
    def body_size(self) -> int:
        """Bytes covered by the CRC (header and fields)."""
        return self._body.size

    @property
    def size(self) -> int:
        """The datagram's length, CRC included."""
        return self._body.size + _CRC.size

    def pack(self, flags: int, seq: int, *fields: object) -> bytes:
        """The datagram of one sample (what a sender does); seq wraps at 2**32."""
        body = self._body.pack(self.magic, self.version, flags, seq & 0xFFFFFFFF, *fields)
        return body + _CRC.pack(crc32(body))

    def unpack(self, data: bytes) -> tuple[int, int, tuple]:
        """(flags, sequence number, the stream's fields) of a well-framed
        datagram; ValueError naming the stream and the defect otherwise."""
        if len(data) != self.size:
            raise ValueError(f"{self.name}: expected {self.size} bytes, got {len(data)} bytes")
        body = bytes(data[: self.body_size])
        magic, version, flags, seq, *fields = self._body.unpack(body)
        if magic != self.magic:
            raise ValueError(f"{self.name}: bad magic {magic!r}, expected {self.magic!r}")
        if version != self.version:
            raise ValueError(f"{self.name}: unsupported version {version}, expected {self.version}")
        (crc,) = _CRC.unpack(bytes(data[self.body_size :]))
        if crc != crc32(body):
            raise ValueError(
                f"{self.name}: CRC mismatch (received 0x{crc:08x}, computed 0x{crc32(body):08x})"
            )
        if flags & ~self.flag_bits:
            raise ValueError(f"{self.name}: reserved flag bits set (flags=0x{flags:04x})")
        return flags, seq, tuple(fields)
