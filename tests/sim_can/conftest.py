"""Fixtures for the sim bus tests: a server in a child process, clients on it."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from sim_can.control import Client  # noqa: E402
from sim_can.launch import ServerProcess  # noqa: E402


@pytest.fixture
def server():
    srv = ServerProcess()
    yield srv
    srv.stop()


@pytest.fixture
def node(server):
    """Factory: node("name") -> a Client opened in rawmode on the test server."""
    clients = []

    def make(name: str | None = None, raw: bool = True) -> Client:
        c = Client(server.host, server.port).open(server.bus, name=name, raw=raw)
        clients.append(c)
        return c

    yield make
    for c in clients:
        c.close()


@pytest.fixture
def wait_receivers(server):
    """wait_receivers(n): until n nodes receive frames. A python-can node starts
    200 ms after its rawmode (sim_can.server.RAWMODE_GRACE_NS) unless it sends."""
    import time

    def wait(n: int, timeout: float = 10.0) -> None:
        with Client(server.host, server.port) as ctl:
            deadline = time.monotonic() + timeout
            while time.monotonic() < deadline:
                if sum(x["rx_open"] for x in ctl.stats()["nodes"]) >= n:
                    return
                time.sleep(0.02)
        raise AssertionError(f"fewer than {n} receiving nodes joined")

    return wait
