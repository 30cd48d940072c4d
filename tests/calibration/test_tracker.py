"""Tracker readings are checked before they are used: finite, in range, fresh, moving."""

from __future__ import annotations

import math
import socket
import time

import numpy as np
import pytest
from turbot.calibration import tracker as tk
from turbot.exitcodes import ExitCode

GOOD = np.array([1.2, 0.3, 1.0, -2.0, 1.5, 3.0])


def sample(psi=GOOD, t=10.0) -> tk.TrackerSample:
    return tk.TrackerSample(t, np.array(psi, dtype=float))


def test_a_good_reading_passes_unchanged() -> None:
    assert np.array_equal(tk.validate(sample(), now_s=10.05), GOOD)


@pytest.mark.parametrize(
    ("reading", "now", "words"),
    [
        (None, 10.0, "no fix"),
        (sample([math.nan, 0, 1, 0, 1, 0]), 10.0, "not a number (theta1)"),
        (sample([1, 0, 1, math.inf, 1, 0]), 10.0, "not a number (delta2)"),
        (sample([1, 0, 1, 0, 4.0, 0]), 10.0, "theta3 = 4 rad"),
        (sample([-0.1, 0, 1, 0, 1, 0]), 10.0, "theta1"),
        (sample([1, 0, 1, 3.5, 1, 0]), 10.0, "delta2 = 3.5 rad"),
        (sample(GOOD, t=10.0), 10.2, "stale: 200 ms old"),
        (tk.TrackerSample(10.0, np.zeros(5)), 10.0, "5 values, 6 are needed"),
    ],
)
def test_garbage_is_refused_with_the_reason(reading, now, words) -> None:
    with pytest.raises(tk.TrackerError) as err:
        tk.validate(reading, now)
    assert words in str(err.value)
    assert err.value.code == ExitCode.FAILED


def test_frozen_detector_needs_the_reading_to_follow_the_command() -> None:
    det = tk.FrozenDetector()
    b0 = tk.bend_vector(math.radians(80), 0.0)
    b1 = tk.bend_vector(math.radians(70), 0.0)
    det.check(0, b0, b0)
    det.check(0, b1, b1 * 0.98)  # followed (a 2 % loss is fine)
    det.reset()
    det.check(0, b0, b0)
    det.check(0, b0 + 1e-4, b0)  # commanded less than 2 deg: no verdict
    with pytest.raises(tk.TrackerError, match=r"frozen: segment 1 was commanded 10\.0 deg"):
        det.check(0, b1, b0)


def test_udp_packet_layout_and_checks() -> None:
    pkt = tk.pack_tracker_packet(7, 1.5, GOOD)
    assert len(pkt) == tk.PACKET_SIZE == 80
    assert pkt[:4] == b"TBTK" and pkt[4:6] == b"\x01\x00" and pkt[6:8] == b"\x01\x00"
    seq, t, psi, fix = tk.unpack_tracker_packet(pkt)
    assert (seq, t, fix) == (7, 1.5, True) and np.array_equal(psi, GOOD)
    bad = bytearray(pkt)
    bad[30] ^= 1
    with pytest.raises(ValueError, match="CRC"):
        tk.unpack_tracker_packet(bytes(bad))
    with pytest.raises(ValueError, match="79 bytes"):
        tk.unpack_tracker_packet(pkt[:-1])


def test_udp_tracker_stamps_on_arrival_and_drops_old_sequence_numbers() -> None:
    clock = {"t": 100.0}
    with tk.UdpTracker(0, "127.0.0.1", clock=lambda: clock["t"]) as tr:
        tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        dest = ("127.0.0.1", tr.port)

        def send(data: bytes) -> None:
            n = tr.rejected + tr.dropped + tr.no_fix + (tr.read().seq if tr.read() else 0)
            tx.sendto(data, dest)
            deadline = time.monotonic() + 1.0
            while time.monotonic() < deadline:  # the receive thread takes it
                if tr.rejected + tr.dropped + tr.no_fix + (tr.read().seq if tr.read() else 0) != n:
                    return
                time.sleep(0.001)

        assert tr.read() is None  # nothing yet: no fix
        send(tk.pack_tracker_packet(5, 0.0, GOOD))
        s = tr.read()
        assert s is not None and s.t_s == 100.0 and s.seq == 5
        clock["t"] = 100.5
        send(tk.pack_tracker_packet(5, 0.0, GOOD + 0.1))  # duplicate
        send(tk.pack_tracker_packet(4, 0.0, GOOD + 0.1))  # reordered
        send(b"garbage")
        s = tr.read()
        assert s is not None and s.seq == 5 and s.t_s == 100.0  # the old sample, now stale
        assert (tr.dropped, tr.rejected) == (2, 1)
        with pytest.raises(tk.TrackerError, match="stale"):
            tk.validate(s, clock["t"])
        send(tk.pack_tracker_packet(6, 0.0, GOOD, fix=False))  # the tracker lost the sensors
        assert tr.read() is None and tr.no_fix == 1
        tx.sendto(tk.pack_tracker_packet(2**32 + 1, 0.0, GOOD), dest)  # seq 1 after 6: older
        time.sleep(0.05)
        assert tr.read() is None and tr.dropped == 3
        tx.close()


def test_the_test_doubles_go_bad_after_n_good_readings() -> None:
    class Fixed:
        def __init__(self) -> None:
            self.t = 0.0

        def read(self):
            self.t += 0.004
            return tk.TrackerSample(self.t, GOOD + self.t)

    nan = tk.NanTracker(Fixed(), after=2)
    assert all(np.isfinite(nan.read().psi).all() for _ in range(2))
    assert np.isnan(nan.read().psi[0])
    frozen = tk.FrozenTracker(Fixed(), after=1)
    first = frozen.read().psi
    later = frozen.read()
    assert np.array_equal(later.psi, first) and later.t_s > 0.004
    stale = tk.StaleTracker(Fixed(), after=1)
    a = stale.read()
    assert stale.read() is a
    assert tk.NoFixTracker().read() is None
    assert tk.OutOfRangeTracker(Fixed()).read().psi[0] == 4.0
