"""The CRC-32 framing shared by the master and tracker UDP streams (turbot.udp_packet),
checked on both streams' packets, each built by hand from its documented layout."""

from __future__ import annotations

import struct
import zlib

import numpy as np
import pytest
from turbot.calibration import tracker as tk
from turbot.control import udp_master as um
from turbot.udp_packet import PacketFormat, seq_newer

PSI = (1.2, 0.1, 1.3, -0.2, 1.4, 0.3)


def tracker_bytes(seq=9, flags=1, magic=b"TBTK", version=1, reserved=b"\0" * 8):
    """A tracker packet from the layout in turbot.calibration.tracker's docstring."""
    body = struct.pack("<4sHHId6d", magic, version, flags, seq, 2.5, *PSI) + reserved
    return body + struct.pack("<I", zlib.crc32(body))


def master_bytes(seq=9, flags=1, magic=b"TBMS", version=1):
    """A master packet from the layout in turbot.control.udp_master's docstring."""
    body = struct.pack("<4sHHId3d4dd", magic, version, flags, seq, 2.5, 1, 2, 3, 1, 0, 0, 0, 0.1)
    return body + struct.pack("<I", zlib.crc32(body))


PARSERS = {
    "tracker": (tracker_bytes, tk.unpack_tracker_packet, 80),
    "master": (master_bytes, um.parse_master_packet, 88),
}


def test_each_stream_keeps_its_documented_size_and_header() -> None:
    assert tk.FORMAT.size == tk.PACKET_SIZE == 80
    assert um.FORMAT.size == um.PACKET_SIZE == 88
    assert tk.pack_tracker_packet(9, 2.5, np.array(PSI)) == tracker_bytes()
    seq, t_s, psi, fix = tk.unpack_tracker_packet(tracker_bytes())
    assert (seq, t_s, fix) == (9, 2.5, True) and np.array_equal(psi, PSI)
    s = um.parse_master_packet(master_bytes())
    assert (s.seq, s.t_s, s.gripper_closed) == (9, 2.5, True)
    assert um.pack_master_packet(s) == master_bytes()


@pytest.mark.parametrize("stream", sorted(PARSERS))
@pytest.mark.parametrize(
    ("defect", "message"),
    [
        (lambda b: b[:-1], r"expected {n} bytes, got {m} bytes"),
        (lambda b: b + b"\0", r"expected {n} bytes, got {p} bytes"),
        ("magic", r"bad magic b'XXXX'"),
        ("version", r"unsupported version 2, expected 1"),
        ("flags", r"reserved flag bits set \(flags=0x8001\)"),
        (lambda b: b[:30] + bytes([b[30] ^ 1]) + b[31:], r"CRC mismatch \(received 0x"),
        # A corrupted header is a CRC error once the identity is right:
        # reserved flag bits are only judged on bytes the sender wrote.
        (lambda b: b[:6] + b"\x01\x80" + b[8:], r"CRC mismatch"),
    ],
)
def test_malformed_datagrams_are_named_by_stream_and_defect(stream, defect, message) -> None:
    make, parse, n = PARSERS[stream]
    if defect == "magic":
        data = make(magic=b"XXXX")
    elif defect == "version":
        data = make(version=2)
    elif defect == "flags":
        data = make(flags=0x8001)
    else:
        data = defect(make())
    with pytest.raises(
        ValueError, match=f"^{stream} packet: " + message.format(n=n, m=n - 1, p=n + 1)
    ):
        parse(data)


def test_tracker_reserved_bytes_stay_outside_the_checks_but_inside_the_crc() -> None:
    # Documented "reserved (zero)"; not judged, as before, but covered by the CRC.
    assert tk.unpack_tracker_packet(tracker_bytes(reserved=b"\x01" * 8))[0] == 9
    bad = bytearray(tracker_bytes())
    bad[70] ^= 1
    with pytest.raises(ValueError, match="CRC mismatch"):
        tk.unpack_tracker_packet(bytes(bad))


def test_a_format_packs_what_it_unpacks_and_wraps_the_sequence_number() -> None:
    f = PacketFormat("test packet", b"TEST", 3, 0x0003, "hd")
    data = f.pack(0x0002, 2**32 + 5, -7, 0.25)
    assert len(data) == f.size == 12 + 2 + 8 + 4
    assert f.unpack(data) == (0x0002, 5, (-7, 0.25))
    assert f.unpack(bytearray(data)) == (0x0002, 5, (-7, 0.25))  # any bytes-like
    with pytest.raises(ValueError, match="magic is 4 bytes"):
        PacketFormat("bad", b"TOOLONG", 1, 0, "d")


@pytest.mark.parametrize(
    ("seq", "last", "newer"),
    [
        (6, 5, True),
        (5, 5, False),  # a duplicate
        (4, 5, False),  # reordered
        (0, 2**32 - 1, True),  # wrap-around
        (2**32 - 1, 0, False),
        (5 + 2**31 - 1, 5, True),  # the farthest ahead that counts as newer
        (5 + 2**31, 5, False),
    ],
)
def test_sequence_numbers_compare_as_serial_numbers(seq, last, newer) -> None:
    assert seq_newer(seq, last) is newer
