"""atheris: turbot.protocol.Codec.decode and the E2E check on arbitrary frames.

Input: bytes 0-1 the identifier (little-endian, 12 bits kept, so ids beyond
the 11-bit range reach the identifier check), byte 2 flags (bit 0: check
E2E), the rest the payload (any length, so the length check is reached).
Documented error: ProtocolError. Invariants: a frame decoded with the E2E
check on is a non-command frame or passes e2e.check; e2e.frame_crc is a byte;
the identifier's node id is the decoded node id.
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _harness import instrumented, main

with instrumented():
    from turbot.protocol import Codec, ProtocolError, e2e, is_command, node_of

CODEC = Codec()


def split(data: bytes) -> tuple[int, int, bytes]:
    if len(data) < 3:
        return 0, 0, b""
    return (data[0] | data[1] << 8) & 0xFFF, data[2], data[3:]


def test_one_input(data: bytes) -> None:
    frame_id, flags, payload = split(data)
    check = bool(flags & 1)
    crc = e2e.frame_crc(frame_id, payload)
    assert 0 <= crc <= 0xFF
    ok = e2e.check(frame_id, payload)
    assert ok == (len(payload) >= 2 and payload[0] == crc)
    try:
        d = CODEC.decode(frame_id, payload, check_e2e=check)
    except ProtocolError:
        return
    assert d.node_id == node_of(frame_id)
    if check and is_command(CODEC.message(d.name)):
        assert ok, "a command frame passed decode with a bad E2E crc"


if __name__ == "__main__":
    main(test_one_input)
