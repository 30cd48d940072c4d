"""python-can reaches the sim bus through its stock socketcand interface.

`can.Bus(interface="socketcand", channel="simcan0", host=..., port=...)`,
and so `python -m can.logger` and `python -m can.player`, work unchanged.
"""

from __future__ import annotations

import itertools
import select
import signal
import subprocess
import sys
import time

import can
import pytest

from sim_can.protocol import CAN_ERR_BUSOFF, CAN_ERR_RESTARTED


def wait_for_nodes(ctl, n: int, timeout: float = 10.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if sum(x["rx_open"] for x in ctl.stats()["nodes"]) >= n:
            return
        time.sleep(0.05)
    raise AssertionError(f"fewer than {n} receiving nodes joined")


def test_two_python_can_buses_talk(server, wait_receivers):
    kw = server.python_can_kwargs()
    with can.Bus(**kw) as a, can.Bus(**kw) as b:
        wait_receivers(2)
        t0 = time.time()
        a.send(can.Message(arbitration_id=0x2C1, data=bytes(range(8)), is_extended_id=False))
        a.send(can.Message(arbitration_id=0x000, data=b"", is_extended_id=False))  # DLC 0
        a.send(can.Message(arbitration_id=0x1ABCDE0, data=b"\x01", is_extended_id=True))
        got = [b.recv(2.0) for _ in range(3)]
    assert all(m is not None for m in got)
    # 0x2C1 took the idle bus first; then arbitration: 0x000 before the extended one
    assert [(m.arbitration_id, m.is_extended_id, bytes(m.data)) for m in got] == [
        (0x2C1, False, bytes(range(8))),
        (0x000, False, b""),
        (0x1ABCDE0, True, b"\x01"),
    ]
    assert all(not m.is_error_frame and m.channel == "simcan0" for m in got)
    assert got[0].timestamp == pytest.approx(t0, abs=1.0)  # server wall clock


def test_bus_off_events_reach_python_can_as_error_frames(server, node):
    ctl = node("ctl", raw=False)
    with can.Bus(**server.python_can_kwargs()) as pc:
        wait_for_nodes(ctl, 1)
        ref = next(n for n in ctl.stats()["nodes"] if n["rx_open"])
        ctl.bus_off(f"#{ref['nid']}", 50)
        off, back = pc.recv(2.0), pc.recv(2.0)
    assert off.is_error_frame and off.arbitration_id == CAN_ERR_BUSOFF
    assert back.is_error_frame and back.arbitration_id == CAN_ERR_RESTARTED
    assert back.timestamp - off.timestamp == pytest.approx(0.050, abs=0.002)


def _can_cli(tool: str, server, *args: str) -> list[str]:
    return [
        sys.executable,
        "-u",
        "-m",
        f"can.{tool}",
        "-i",
        "socketcand",
        "--bus-kwargs",
        f"host={server.host}",
        f"port={server.port}",
        "-c",  # also ends the --bus-kwargs list
        server.bus,
        *args,
    ]


def test_can_logger_records_the_bus(server, node, tmp_path):
    log = tmp_path / "bus.asc"
    ctl = node("ctl", raw=False)
    proc = subprocess.Popen(
        _can_cli("logger", server, "-f", str(log)),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        wait_for_nodes(ctl, 1)
        tx = node("tx")
        frames = [(0x100 + k, bytes([k] * (k % 9))) for k in range(30)]
        for i, d in frames:
            tx.send(i, d)
            time.sleep(0.002)
        time.sleep(0.2)
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            _out, err = proc.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            raise
    assert proc.returncode == 0, err
    logged = [m for m in can.LogReader(str(log)) if not m.is_error_frame]
    assert [(m.arbitration_id, bytes(m.data)) for m in logged] == frames


def test_can_player_replays_a_log_onto_the_bus(server, node, tmp_path):
    log = tmp_path / "replay.asc"
    t = 1000.0
    with can.Logger(str(log)) as writer:
        for k in range(20):
            writer.on_message_received(
                can.Message(
                    timestamp=t + 0.010 * k,
                    arbitration_id=0x0C1 + (k % 3),
                    data=bytes([k, 0xAA]),
                    is_extended_id=False,
                )
            )
    rx = node("rx")
    proc = subprocess.run(
        _can_cli("player", server, str(log)), capture_output=True, text=True, timeout=30
    )
    assert proc.returncode == 0, proc.stderr
    got = rx.recv_n(20, timeout=5.0)
    sent = [(0x0C1 + (k % 3), bytes([k, 0xAA])) for k in range(20)]
    # Frames the player happens to hand over together (its start-up is slow)
    # are arbitrated, so only the order per identifier is the log's order.
    assert sorted((m.can_id, m.data) for m in got) == sorted(sent)
    for can_id in (0x0C1, 0x0C2, 0x0C3):
        assert [m.data for m in got if m.can_id == can_id] == [d for i, d in sent if i == can_id]
    # The player paces by the log's timestamps (10 ms apart), as the server
    # timestamps show, give or take the player's own sleep jitter.
    gaps = sorted(b.timestamp - a.timestamp for a, b in itertools.pairwise(got))
    assert gaps[len(gaps) // 2] == pytest.approx(0.010, abs=0.003)


def test_can_viewer_shows_the_bus(server, node):
    # can.viewer is a curses program: give it a pseudo-terminal of its own.
    import fcntl
    import os
    import pty
    import struct
    import termios

    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 40, 120, 0, 0))
    proc = subprocess.Popen(
        _can_cli("viewer", server),
        stdin=slave,
        stdout=slave,
        stderr=slave,
        env={**os.environ, "TERM": "xterm"},
        start_new_session=True,
    )
    os.close(slave)
    screen = bytearray()

    def drain(seconds: float) -> None:
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            ready, _, _ = select.select([master], [], [], 0.05)
            if ready:
                try:
                    screen.extend(os.read(master, 65536))
                except OSError:
                    return

    try:
        ctl = node("ctl", raw=False)
        deadline = time.monotonic() + 10
        while sum(x["rx_open"] for x in ctl.stats()["nodes"]) < 1:
            drain(0.05)
            assert time.monotonic() < deadline, "can.viewer never joined the bus"
        tx = node("tx")
        for k in range(20):
            tx.send(0x2C1, bytes([k, 0xA5]))
            drain(0.01)
        drain(1.0)
        assert proc.poll() is None, screen.decode(errors="replace")
    finally:
        proc.terminate()
        proc.wait(timeout=10)
        os.close(master)
    text = screen.decode(errors="replace")
    assert "2C1" in text and "A5" in text and "Traceback" not in text
