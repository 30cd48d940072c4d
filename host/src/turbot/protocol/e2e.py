"""End-to-end protection of command frames; mirror of firmware/core/e2e.h.

byte 0 = CRC-8/SAE-J1850 (poly 0x1D, init 0xFF, xor-out 0xFF) over the 11-bit
identifier as two little-endian bytes, then bytes 1..dlc-1; byte 1 = the 8-bit
alive counter. The shared test vectors keep both sides byte-identical.
"""

from __future__ import annotations

_POLY = 0x1D


def _table() -> tuple[int, ...]:
    rows = []
    for byte in range(256):
        crc = byte
        for _ in range(8):
            crc = ((crc << 1) ^ _POLY) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
        rows.append(crc)
    return tuple(rows)


_TABLE = _table()


def _update(crc: int, data: bytes | bytearray) -> int:
    for byte in data:
        crc = _TABLE[crc ^ byte]
    return crc


def crc8(data: bytes | bytearray) -> int:
    """Plain CRC-8/SAE-J1850 of a byte string (check("123456789") == 0x4B)."""
    return _update(0xFF, data) ^ 0xFF


def frame_crc(frame_id: int, data: bytes | bytearray) -> int:
    """CRC of a command frame: identifier (2 bytes LE) then data[1:]."""
    header = bytes((frame_id & 0xFF, (frame_id >> 8) & 0x07))
    return _update(_update(0xFF, header), data[1:]) ^ 0xFF


def protect(frame_id: int, data: bytes | bytearray, counter: int) -> bytes:
    """Return data with the counter in byte 1 and the CRC in byte 0."""
    if len(data) < 2:
        raise ValueError("a protected frame needs at least 2 bytes (crc, counter)")
    if not 0 <= counter <= 255:
        raise ValueError(f"counter {counter} outside 0..255")
    out = bytearray(data)
    out[1] = counter
    out[0] = frame_crc(frame_id, out)
    return bytes(out)


def check(frame_id: int, data: bytes | bytearray) -> bool:
    """True when the frame's CRC byte matches its contents."""
    return len(data) >= 2 and data[0] == frame_crc(frame_id, data)
