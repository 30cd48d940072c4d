"""UDP master stream: packet format, validation, duplicates, staleness, a real socket."""

from __future__ import annotations

import math
import socket
import struct
import time
import zlib

import numpy as np
import pytest
from turbot.control import MasterSample, UdpMasterSource, pack_master_packet, parse_master_packet
from turbot.control.udp_master import PACKET_SIZE


def sample(seq=1, closed=True, pos=(1.0, -2.0, 3.5), quat=(1.0, 0.0, 0.0, 0.0)):
    return MasterSample(seq, 12.5, np.array(pos), np.array(quat), closed, 0.3)


QUAT_04_ABOUT_Y = (math.cos(0.2), 0.0, math.sin(0.2), 0.0)  # 0.4 rad about y


def crafted(seq=7, flags=1, magic=b"TBMS", version=1, quat=QUAT_04_ABOUT_Y):
    """A packet built by hand from the documented layout (not via pack_master_packet)."""
    body = struct.pack(
        "<4sHHId3d4dd", magic, version, flags, seq, 3.25, 10.0, 20.0, 30.0, *quat, 0.5
    )
    return body + struct.pack("<I", zlib.crc32(body))


def test_documented_layout_parses():
    s = parse_master_packet(crafted())
    assert PACKET_SIZE == 88
    assert s.seq == 7 and s.t_s == 3.25 and s.gripper_closed
    assert np.allclose(s.position_mm, [10, 20, 30])
    assert np.allclose(s.rotation[:, 2], [math.sin(0.4), 0, math.cos(0.4)])  # 0.4 rad about y
    assert s.gripper_angle_rad == 0.5


def test_pack_parse_round_trip():
    s = sample(seq=2**32 - 1, closed=False)
    back = parse_master_packet(pack_master_packet(s))
    assert back.seq == s.seq and not back.gripper_closed
    assert np.array_equal(back.position_mm, s.position_mm)


@pytest.mark.parametrize(
    ("data", "message"),
    [
        (crafted()[:-1], "expected 88 bytes, got 87"),
        (crafted() + b"\0", "expected 88 bytes, got 89"),
        (b"", "expected 88 bytes, got 0"),
        (crafted(magic=b"XXXX"), "bad magic"),
        (crafted(version=2), "unsupported version 2"),
        (crafted(flags=0x8001), "reserved flag bits"),
        (crafted(quat=(2.0, 0.0, 0.0, 0.0)), "quaternion norm"),
        (crafted(quat=(math.nan, 0.0, 0.0, 0.0)), "non-finite"),
    ],
)
def test_malformed_packets_are_rejected_with_a_clear_reason(data, message):
    with pytest.raises(ValueError, match=message):
        parse_master_packet(data)


def test_corrupted_byte_fails_the_crc():
    data = bytearray(crafted())
    data[30] ^= 0x01
    with pytest.raises(ValueError, match="CRC"):
        parse_master_packet(bytes(data))


def test_rejected_datagram_changes_nothing():
    src = UdpMasterSource(bind=None, clock=lambda: 100.0)
    src.feed(crafted(seq=5))
    before = (src.latest, src.latest_rx_s, src.accepted, src.dropped_old)
    for bad in (crafted(seq=6)[:40], crafted(seq=6, magic=b"ABCD")):
        with pytest.raises(ValueError):
            src.feed(bad)
        assert (src.latest, src.latest_rx_s, src.accepted, src.dropped_old) == before


def test_duplicates_and_reordered_samples_are_dropped_wraparound_is_not():
    src = UdpMasterSource(bind=None, clock=lambda: 0.0)
    assert src.feed(crafted(seq=10)) is not None
    assert src.feed(crafted(seq=10)) is None  # duplicate
    assert src.feed(crafted(seq=9)) is None  # reordered (older)
    assert src.dropped_old == 2 and src.latest.seq == 10
    wrap = UdpMasterSource(bind=None, clock=lambda: 0.0)
    wrap.feed(crafted(seq=2**32 - 2))
    assert wrap.feed(crafted(seq=2**32 - 1)) is not None
    assert wrap.feed(crafted(seq=0)) is not None  # wrapped: newer (serial arithmetic)
    assert wrap.feed(crafted(seq=2**32 - 1)) is None  # now older
    assert wrap.latest.seq == 0


def test_stale_stream_reads_as_no_sample():
    now = [0.0]
    src = UdpMasterSource(bind=None, timeout_s=0.05, clock=lambda: now[0])
    src.feed(crafted(seq=1))
    assert src.read(0.0) is not None
    now[0] = 0.2
    assert src.read(0.2) is None


def test_real_socket_stream():
    with UdpMasterSource(("127.0.0.1", 0), timeout_s=1.0) as src:
        tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            addr = src.address
            tx.sendto(pack_master_packet(sample(seq=1)), addr)
            tx.sendto(b"garbage", addr)
            tx.sendto(pack_master_packet(sample(seq=2, pos=(4.0, 5.0, 6.0))), addr)
            deadline = time.monotonic() + 2.0
            got = None
            while time.monotonic() < deadline:
                got = src.read(0.0)
                if got is not None and got.seq == 2 and src.rejected == 1:
                    break
                time.sleep(0.005)
        finally:
            tx.close()
        assert got is not None and got.seq == 2
        assert np.allclose(got.position_mm, [4, 5, 6])
        assert src.rejected == 1 and "expected 88 bytes" in src.last_error
