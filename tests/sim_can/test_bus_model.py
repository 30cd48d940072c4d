"""The bus model on a fake clock: arbitration, exact timing, faults, statistics.

The server adds only sockets around this model, so these tests pin the
semantics exactly; test_server.py checks that they survive the real clock.
"""

from __future__ import annotations

import pytest

from sim_can.bitstream import ERROR_FRAME_BITS, TRAILER_BITS, frame_bits
from sim_can.bus import ACTIVE, BUSOFF, PASSIVE, Bus, Faults
from sim_can.control import parse_received
from sim_can.protocol import (
    CAN_ERR_BUSERROR,
    CAN_ERR_BUSOFF,
    CAN_ERR_CRTL,
    CAN_ERR_CRTL_ACTIVE,
    CAN_ERR_CRTL_TX_PASSIVE,
    CAN_ERR_PROT,
    CAN_ERR_PROT_TX,
    CAN_ERR_RESTARTED,
    Frame,
    ProtocolError,
    split_messages,
)

US = 1000
MS = 1_000_000


def make_bus(**faults) -> Bus:
    return Bus(faults=Faults(**faults), now_ns=0, epoch_ns=0)


def node(bus: Bus, name: str):
    n = bus.add_node(name)
    n.rx_open = True
    return n


def take(n):
    msgs = [parse_received(m) for m in split_messages(n.out)]
    return [m for m in msgs if m is not None]


def f(can_id: int, data: bytes = b"\x11\x22") -> Frame:
    return Frame(can_id, data)


def test_lowest_identifier_wins_among_frames_pending_at_idle():
    bus = make_bus()
    a, b, c, rx = (node(bus, x) for x in "abcr")
    bus.submit(a, f(0x400), 0)
    bus.advance(0)  # 0x400 takes the idle bus at t = 0
    bus.submit(b, f(0x300), 10 * US)
    bus.submit(b, f(0x100), 10 * US)
    bus.submit(c, f(0x200), 20 * US)
    bus.submit(c, f(0x050), 30 * US)
    bus.advance(30 * US)
    bus.advance(10 * MS)
    got = take(rx)
    assert [m.can_id for m in got] == [0x400, 0x050, 0x100, 0x200, 0x300]
    # back to back: each ends exactly its own bit count after the previous one
    t = 0
    for m in got:
        t += frame_bits(m.can_id, m.data) * US
        assert round(m.timestamp * 1e9) == t
    assert [m.can_id for m in take(a)] == [0x050, 0x100, 0x200, 0x300]  # not its own


def test_sender_does_not_receive_its_own_frames():
    bus = make_bus()
    a, rx = node(bus, "a"), node(bus, "rx")
    bus.submit(a, f(0x123), 0)
    bus.advance(MS)
    assert [m.can_id for m in take(rx)] == [0x123]
    assert take(a) == []


def test_frame_arriving_after_idle_waits_even_with_higher_priority():
    bus = make_bus()
    a, b, rx = node(bus, "a"), node(bus, "b"), node(bus, "rx")
    bus.submit(a, f(0x300), 0)
    bus.submit(a, f(0x301), 0)
    bus.advance(0)
    end1 = frame_bits(0x300, b"\x11\x22") * US
    # 0x100 arrives 1 us after the bus went idle and 0x301 already started
    bus.submit(b, f(0x100), end1 + US)
    bus.advance(end1 + US)
    bus.advance(10 * MS)
    assert [m.can_id for m in take(rx)] == [0x300, 0x301, 0x100]


def test_idle_bus_starts_a_frame_at_its_arrival_and_delivers_at_its_end():
    bus = make_bus()
    a, rx = node(bus, "a"), node(bus, "rx")
    bus.submit(a, f(0x2C1, bytes(range(8))), 5 * MS)
    end = 5 * MS + frame_bits(0x2C1, bytes(range(8))) * US
    bus.advance(end - 1)
    assert take(rx) == []  # never before the last bit is on the wire
    assert bus.next_wakeup_ns() == end
    bus.advance(end)
    (m,) = take(rx)
    assert round(m.timestamp * 1e9) == end and m.data == bytes(range(8))


def test_standard_beats_extended_with_the_same_base_identifier():
    bus = make_bus()
    a, b, rx = node(bus, "a"), node(bus, "b"), node(bus, "rx")
    bus.submit(a, f(0x7FF), 0)  # occupy the bus
    bus.advance(0)
    bus.submit(a, Frame(0x123 << 18, b"", extended=True), US)
    bus.submit(b, Frame(0x123, b""), US)
    bus.submit(b, Frame(0x122 << 18 | 0x3FFFF, b"", extended=True), US)
    bus.advance(MS)
    got = [(m.can_id, m.extended) for m in take(rx)]
    assert got == [
        (0x7FF, False),
        ((0x122 << 18) | 0x3FFFF, True),
        (0x123, False),
        (0x123 << 18, True),
    ]


def test_fifo_order_keeps_a_nodes_submission_order():
    bus = Bus(faults=Faults(), now_ns=0, epoch_ns=0, tx_order="fifo")  # every node FIFO
    a, b, rx = node(bus, "a"), node(bus, "b"), node(bus, "rx")
    for can_id in (0x300, 0x200, 0x100):
        bus.submit(a, f(can_id), 0)
    bus.submit(b, f(0x250), 0)
    bus.advance(MS)
    # Each node presents its oldest frame: heads 0x300 (a) and 0x250 (b), so
    # 0x250 wins, then a's frames go in submission order despite their ids.
    assert [m.can_id for m in take(rx)] == [0x250, 0x300, 0x200, 0x100]


def test_load_statistic_is_busy_time_over_elapsed():
    bus = make_bus()
    a, _rx = node(bus, "a"), node(bus, "rx")
    expected_bits = 0
    for k in range(100):  # 100 frames in 100 ms, 1 per ms
        data = bytes([k, 255 - k, 0x55])
        bus.submit(a, f(0x2C1, data), k * MS)
        bus.advance(k * MS)
        expected_bits += frame_bits(0x2C1, data)
    bus.advance(100 * MS)
    snap = bus.snapshot(100 * MS)
    assert snap["bits"] == expected_bits and snap["frames"] == 100
    assert snap["load"] == pytest.approx(expected_bits * US / (100 * MS), rel=1e-12)
    assert snap["frames_per_s"] == pytest.approx(1000.0)
    assert snap["per_id"]["0x2C1"]["frames"] == 100
    assert snap["per_id"]["0x2C1"]["bits"] == expected_bits
    assert snap["stuff_bits"] == expected_bits - 100 * (34 + 24 + 13)


def test_drop_loses_frames_for_every_receiver_but_spends_bus_time():
    bus = make_bus(drop=0.25, seed=11)
    a, rx1, rx2 = node(bus, "a"), node(bus, "rx1"), node(bus, "rx2")
    for k in range(2000):
        bus.submit(a, f(0x100, k.to_bytes(2, "little")), 0)
    bus.advance(10**9)
    got1, got2 = take(rx1), take(rx2)
    snap = bus.snapshot(10**9)
    assert snap["frames"] == 2000  # all were on the wire
    assert len(got1) == len(got2) == 2000 - snap["dropped"]
    assert 0.22 < snap["dropped"] / 2000 < 0.28  # 25 % +- 4 sigma
    assert [m.data for m in got1] == [m.data for m in got2]


def test_corruption_sends_error_frames_and_the_controller_retransmits():
    bus = make_bus(corrupt=1.0)
    a, rx = node(bus, "a"), node(bus, "rx")
    bus.submit(a, f(0x0C1, bytes(8)), 0)
    bus.advance(0)  # the transmission starts, doomed
    bus.set_fault("corrupt", "0")  # applies from the next transmission on
    bits = frame_bits(0x0C1, bytes(8))
    bad_bits = bits - TRAILER_BITS + 3 + ERROR_FRAME_BITS
    bus.advance(bad_bits * US)
    (err,) = take(rx)
    assert err.kind == "error" and err.can_id == CAN_ERR_PROT | CAN_ERR_BUSERROR
    assert err.data[2] & CAN_ERR_PROT_TX == 0 and round(err.timestamp * 1e9) == bad_bits * US
    (own,) = take(a)
    assert own.kind == "error" and own.data[2] & CAN_ERR_PROT_TX
    assert bus.nodes[a.nid].tec == 8
    bus.advance(10 * MS)
    (ok,) = take(rx)
    assert ok.kind == "frame" and round(ok.timestamp * 1e9) == (bad_bits + bits) * US
    assert a.tec == 7  # -1 per successful transmission
    assert bus.snapshot(10 * MS)["corrupted"] == 1


def test_persistent_errors_go_error_passive_then_bus_off_then_recover():
    bus = make_bus(corrupt=1.0, busoff_recovery_ms=50)
    a, b, rx = node(bus, "a"), node(bus, "b"), node(bus, "rx")
    bus.submit(a, f(0x100), 0)
    bus.advance(20 * MS)  # 32 attempts of ~80 bits take ~2.6 ms
    events = [m for m in take(a) if m.can_id & (CAN_ERR_CRTL | CAN_ERR_BUSOFF)]
    assert [(m.can_id, m.data[1]) for m in events] == [
        (CAN_ERR_CRTL, CAN_ERR_CRTL_TX_PASSIVE),
        (CAN_ERR_BUSOFF, 0),
    ]
    assert a.state == BUSOFF and a.pending_count() == 0
    t_off = events[1].timestamp
    # a is off the bus: its frames are not sent, b's still are
    bus.set_fault("corrupt", "0")
    assert bus.submit(a, f(0x101), 20 * MS) is False
    bus.submit(b, f(0x200), 20 * MS)
    bus.advance(21 * MS)
    assert [m.can_id for m in take(rx) if m.kind == "frame"] == [0x200]
    assert take(a) == []  # a bus-off node receives nothing
    bus.advance(100 * MS)
    (restart,) = take(a)
    assert restart.can_id == CAN_ERR_RESTARTED
    assert restart.timestamp - t_off == pytest.approx(0.050, abs=1e-6)
    assert a.state == ACTIVE and a.tec == 0
    bus.submit(a, f(0x102), 100 * MS)
    bus.advance(101 * MS)
    assert [m.can_id for m in take(rx)] == [0x102]


def test_error_passive_returns_to_active_when_the_counter_decays():
    bus = make_bus(corrupt=1.0)
    a, _rx = node(bus, "a"), node(bus, "rx")
    bus.submit(a, f(0x100), 0)
    t = 0
    while a.state != PASSIVE:
        t += 50 * US
        bus.advance(t)
    bus.set_fault("corrupt", "0")
    take(a)
    for _ in range(10):
        bus.submit(a, f(0x100), t)
    bus.advance(t + 10 * MS)
    (active,) = [m for m in take(a) if m.can_id == CAN_ERR_CRTL]
    assert active.can_id == CAN_ERR_CRTL and active.data[1] == CAN_ERR_CRTL_ACTIVE


def test_delay_and_jitter_shift_delivery_but_never_reorder():
    bus = make_bus(delay_us=500, jitter_us=300, seed=3)
    a, rx = node(bus, "a"), node(bus, "rx")
    ends = []
    t = 0
    for k in range(200):
        data = k.to_bytes(2, "little")
        bus.submit(a, f(0x100, data), 0)
        t += frame_bits(0x100, data) * US
        ends.append(t)
    bus.advance(ends[0] + 499 * US)
    assert take(rx) == []
    bus.advance(10**9)
    got = take(rx)
    assert [int.from_bytes(m.data, "little") for m in got] == list(range(200))
    stamps = [round(m.timestamp * 1e9) for m in got]
    assert stamps == sorted(stamps)
    for end, stamp in zip(ends, stamps, strict=True):
        assert end + 500 * US <= stamp
    assert any(stamp > end + 500 * US for end, stamp in zip(ends, stamps, strict=True))


def test_babbler_at_a_rate_and_back_to_back_starving_lower_priorities():
    bus = make_bus()
    a, rx = node(bus, "a"), node(bus, "rx")
    bus.set_babbler(0x010, 1000.0, 8, 0)
    for t in range(0, 100 * MS, 100 * US):
        bus.advance(t)
    got = take(rx)
    assert len(got) == 100 and {m.can_id for m in got} == {0x010}
    # back to back at the top priority: a's 0x100 never gets the bus
    bus.set_babbler(0x000, 0, 8, 100 * MS)
    bus.submit(a, f(0x100), 100 * MS)
    for t in range(100 * MS, 150 * MS, 100 * US):
        bus.advance(t)
    got = take(rx)
    assert got and {m.can_id for m in got} == {0x000}
    assert 50 * MS / (frame_bits(0, bytes(8)) * US) - len(got) < 30  # it filled the bus
    bus.stop_babbler()
    bus.advance(151 * MS)
    assert 0x100 in [m.can_id for m in take(rx)]


def test_manual_bus_off_with_recovery_time_and_manual_recovery():
    bus = make_bus()
    a, rx = node(bus, "unit"), node(bus, "rx")
    bus.submit(a, f(0x2C1), 0)
    bus.advance(MS)
    assert bus.find_node("tx:2C1") is a and bus.find_node("unit") is a
    assert bus.find_node(f"#{a.nid}") is a
    take(rx)
    bus.bus_off(a, MS, recovery_ms=20)
    bus.advance(MS)
    (ev,) = take(a)
    assert ev.can_id == CAN_ERR_BUSOFF
    bus.submit(a, f(0x2C1), 2 * MS)
    bus.advance(20 * MS)
    assert take(rx) == [] and a.tx_dropped == 1
    bus.advance(21 * MS)
    (ev,) = take(a)
    assert ev.can_id == CAN_ERR_RESTARTED and round(ev.timestamp * 1e9) == 21 * MS
    # recovery 0: stays off until recover()
    bus.bus_off(a, 30 * MS, recovery_ms=0)
    bus.advance(10**9)
    assert a.state == BUSOFF
    bus.recover(a, 10**9)
    bus.advance(10**9)
    assert [m.can_id for m in take(a)] == [CAN_ERR_BUSOFF, CAN_ERR_RESTARTED]
    with pytest.raises(ProtocolError, match="not bus-off"):
        bus.recover(a, 10**9)


@pytest.mark.parametrize(
    ("key", "value", "message"),
    [
        ("drop", "1.5", "outside"),
        ("corrupt", "-0.1", "outside"),
        ("delay_us", "2.5", "integer"),
        ("jitter_us", "x", "not a number"),
        ("speed", "1", "unknown key"),
    ],
)
def test_bad_fault_settings_are_refused_and_change_nothing(key, value, message):
    bus = make_bus()
    before = dict(vars(bus.faults))
    with pytest.raises(ProtocolError, match=message):
        bus.set_fault(key, value)
    assert vars(bus.faults) == before


def test_unknown_node_references_name_the_connected_nodes():
    bus = make_bus()
    node(bus, "host")
    with pytest.raises(ProtocolError, match="host"):
        bus.find_node("unit")
    with pytest.raises(ProtocolError, match="nobody has transmitted"):
        bus.find_node("tx:123")


def test_per_node_fifo_order_switch_keeps_pending_frames():
    bus = make_bus()
    a, rx = node(bus, "a"), node(bus, "rx")
    bus.submit(a, f(0x7FF), 0)
    bus.advance(0)
    for can_id in (0x300, 0x100, 0x200):
        bus.submit(a, f(can_id), US)
    bus.advance(US)
    bus.set_tx_order(a, "fifo")
    bus.advance(MS)
    assert [m.can_id for m in take(rx)] == [0x7FF, 0x300, 0x100, 0x200]
    with pytest.raises(ProtocolError, match="priority"):
        bus.set_tx_order(a, "random")
