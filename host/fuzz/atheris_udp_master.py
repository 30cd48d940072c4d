"""atheris: the UDP master packet parser (turbot.control.udp_master).

Input: byte 0 flags (bit 0: recompute the CRC-32 so the checks behind it are
reached), the rest the datagram. Documented error: ValueError, and then the
source's state is unchanged. Invariants: an accepted sample has a finite
position and a unit quaternion; feeding never moves ``latest`` backwards.
"""

from __future__ import annotations

import math
import sys
import zlib
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _harness import instrumented, main

with instrumented():
    from turbot.control import udp_master

SOURCE = udp_master.UdpMasterSource(bind=None, clock=lambda: 0.0)
BODY = udp_master.PACKET_SIZE - 4


def test_one_input(data: bytes) -> None:
    if not data:
        return
    datagram = data[1:]
    if data[0] & 1 and len(datagram) == udp_master.PACKET_SIZE:
        body = datagram[:BODY]
        datagram = body + (zlib.crc32(body) & 0xFFFFFFFF).to_bytes(4, "little")
    before = (SOURCE.latest, SOURCE.accepted, SOURCE.dropped_old)
    try:
        sample = SOURCE.feed(datagram, rx_time_s=0.0)
    except ValueError:
        assert (SOURCE.latest, SOURCE.accepted, SOURCE.dropped_old) == before
        return
    if sample is not None:
        assert all(math.isfinite(float(x)) for x in sample.position_mm)
        norm = math.sqrt(sum(float(q) ** 2 for q in sample.quaternion_wxyz))
        assert abs(norm - 1.0) < 1e-9


if __name__ == "__main__":
    main(test_one_input)
