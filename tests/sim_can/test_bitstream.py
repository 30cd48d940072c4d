"""Frame bit lengths: CRC-15, stuffing and the fixed trailer, against hand-checked frames."""

from __future__ import annotations

import random

import pytest

from sim_can import bitstream as b


def test_crc15_catalogue_check_value():
    # reveng catalogue, CRC-15/CAN: poly 0x4599, init 0, check("123456789") = 0x059E
    assert b.crc15_bytes(b"123456789") == 0x059E
    bits = "".join(f"{c:08b}" for c in b"123456789")
    assert b.crc15_bits(bits) == 0x059E


# Each row: id, data, the unstuffed SOF..CRC stream (fields separated by
# spaces for reading), the stuffed stream, and the total including the 13
# trailer bits. The stuffed streams were checked by hand: a complementary bit
# after every 5 equal bits, the stuff bit starting the next run.
HAND_FRAMES = [
    # All dominant: 34 zeros -> a stuff bit after every 5 zeros: 6 stuff bits.
    (
        0x000,
        b"",
        "0 00000000000 0 0 0 0000 000000000000000",
        "00000 1 00000 1 00000 1 00000 1 00000 1 00000 1 0000",
        34 + 6 + 13,
    ),
    # Recessive identifier: 0 11111[0]11111[0]1 000 0000 + CRC 0x272F (8 zeros
    # across DLC and CRC start -> one more stuff bit).
    (
        0x7FF,
        b"",
        "0 11111111111 0 0 0 0000 010011100101111",
        "011111 0 11111 0 100000 1 00010011100101111",
        34 + 3 + 13,
    ),
    # ESTOP-like frame: id 0, one zero byte; CRC 0x4426.
    (
        0x000,
        b"\x00",
        "0 00000000000 0 0 0 0001 00000000 100010000100110",
        "00000 1 00000 1 00000 1 000100000 1 000100010000100110",
        42 + 4 + 13,
    ),
    # Alternating bits: only the r0/DLC region stuffs once; CRC 0x1B04.
    (
        0x555,
        b"\x55" * 8,
        "0 10101010101 0 0 0 1000 " + "01010101" * 8 + " 001101100000100",
        "0 10101010101 000 1000 " + "01010101" * 8 + " 0011011 00000 1 100",
        98 + 1 + 13,
    ),
]


@pytest.mark.parametrize(("can_id", "data", "raw", "stuffed", "total"), HAND_FRAMES)
def test_hand_computed_frames(can_id, data, raw, stuffed, total):
    raw = raw.replace(" ", "")
    stuffed = stuffed.replace(" ", "")
    assert b.stuffable_bits(can_id, data) == raw
    assert b.stuff(raw) == stuffed
    assert b.count_stuff_bits(raw) == len(stuffed) - len(raw)
    assert b.frame_bits(can_id, data) == total


def test_stuffed_stream_never_has_six_equal_bits_and_unstuffs_back():
    rng = random.Random(7)
    for _ in range(500):
        can_id, data = rng.randrange(0x800), rng.randbytes(rng.randrange(9))
        raw = b.stuffable_bits(can_id, data)
        st = b.stuff(raw)
        assert "000000" not in st and "111111" not in st
        # receiver side: drop the bit after each run of five
        out, run, prev, skip = [], 0, "", False
        for bit in st:
            if skip:
                skip, prev, run = False, bit, 1
                continue
            out.append(bit)
            run = run + 1 if bit == prev else 1
            prev = bit
            if run == 5:
                skip = True
        assert "".join(out) == raw


def test_byte_table_crc_equals_bitwise_definition_with_unaligned_header():
    rng = random.Random(3)
    for _ in range(300):
        can_id, data = rng.randrange(0x800), rng.randbytes(rng.randrange(9))
        raw = b.stuffable_bits(can_id, data)
        assert int(raw[-15:], 2) == b.crc15_bits(raw[:-15])
        ext = b.stuffable_bits(rng.randrange(1 << 29), data, extended=True)
        assert len(ext) == 54 + 8 * len(data)
        assert int(ext[-15:], 2) == b.crc15_bits(ext[:-15])


def test_lengths_within_the_worst_case_bound():
    # Davis et al. 2007: 135 bits for 8 standard bytes, 55 for an empty frame.
    assert b.worst_case_bits(8) == 135 and b.worst_case_bits(0) == 55
    assert b.worst_case_bits(8, extended=True) == 160
    rng = random.Random(5)
    for _ in range(2000):
        n = rng.randrange(9)
        bits = b.frame_bits(rng.randrange(0x800), rng.randbytes(n))
        assert 47 + 8 * n <= bits <= b.worst_case_bits(n)
    # extended frame, no stuffing possible below 67 + 8n bits
    assert b.frame_bits(0x15555555, b"", extended=True) >= 67


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"can_id": 0x800, "data": b""}, "exceeds 11 bits"),
        ({"can_id": 1 << 29, "data": b"", "extended": True}, "exceeds 29 bits"),
        ({"can_id": 1, "data": bytes(9)}, "0..8"),
    ],
)
def test_bad_frames_are_refused(kwargs, message):
    with pytest.raises(ValueError, match=message):
        b.stuffable_bits(**kwargs)
