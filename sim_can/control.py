"""A small synchronous client of the sim bus: control commands, and a raw node.

python-can programs use `can.Bus(interface="socketcand", channel="simcan0",
host=..., port=...)`; this client is for fault injection, statistics, tests
and benchmarks, where the extensions and exact timestamps matter.
"""

from __future__ import annotations

import json
import socket
import time
from collections import deque
from dataclasses import dataclass

from .protocol import split_messages
from .server import DEFAULT_PORT


class SimCanError(RuntimeError):
    """The server refused a command (< nak >) or the connection failed."""


@dataclass(frozen=True, slots=True)
class Received:
    kind: str  # "frame" or "error"
    can_id: int  # identifier, or the error class for "error"
    timestamp: float  # server clock (wall time of the end of frame)
    data: bytes
    extended: bool = False


def parse_received(text: str) -> Received | None:
    words = text.split()
    if len(words) < 3 or words[0] not in ("frame", "error"):
        return None
    data = bytes.fromhex(words[3]) if len(words) > 3 else b""
    return Received(words[0], int(words[1], 16), float(words[2]), data, len(words[1]) > 3)


class Client:
    def __init__(
        self, host: str = "127.0.0.1", port: int = DEFAULT_PORT, timeout: float = 5.0
    ) -> None:
        try:
            self.sock = socket.create_connection((host, port), timeout=timeout)
        except OSError as exc:
            raise SimCanError(f"no sim_can server at {host}:{port} ({exc})") from None
        self.sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self.timeout = timeout
        self._buf = bytearray()
        self._messages: deque[str] = deque()
        self._rx: deque[Received] = deque()
        hello = self._next_message(timeout)
        if hello != "hi":
            raise SimCanError(f"expected '< hi >', got {hello!r}")

    def close(self) -> None:
        self.sock.close()

    def __enter__(self) -> Client:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ---- plumbing --------------------------------------------------------
    def _fill(self, timeout: float | None) -> bool:
        self.sock.settimeout(timeout)
        try:
            data = self.sock.recv(65536)
        except (TimeoutError, BlockingIOError):
            return False
        if not data:
            raise SimCanError("server closed the connection")
        self._buf += data
        self._messages.extend(split_messages(self._buf))
        return True

    def _next_message(self, timeout: float | None) -> str | None:
        deadline = None if timeout is None else time.monotonic() + timeout
        while not self._messages:
            left = None if deadline is None else max(deadline - time.monotonic(), 0.0)
            if not self._fill(left) and deadline is not None and time.monotonic() >= deadline:
                return None
        return self._messages.popleft()

    def command(self, text: str) -> str:
        """Send `< text >`, return the reply (frames arriving meanwhile are kept)."""
        self.sock.sendall(f"< {text} >".encode())
        deadline = time.monotonic() + self.timeout
        while True:
            msg = self._next_message(max(deadline - time.monotonic(), 0.0))
            if msg is None:
                raise SimCanError(f"no reply to {text!r}")
            rx = parse_received(msg)
            if rx is not None:
                self._rx.append(rx)
                continue
            if msg.startswith("nak"):
                raise SimCanError(msg[4:])
            return msg

    # ---- node ------------------------------------------------------------
    def open(self, bus: str = "simcan0", name: str | None = None, raw: bool = True) -> Client:
        if name:
            self.command(f"name {name}")
        self.command(f"open {bus}")
        if raw:
            self.command("rawmode")
            self.command("echo")  # frames flow from here on (see server.RAWMODE_GRACE_NS)
        return self

    def send(self, can_id: int, data: bytes = b"", extended: bool = False) -> None:
        self.sock.sendall(format_send(can_id, data, extended))

    def send_many(self, frames: list[tuple[int, bytes]]) -> None:
        self.sock.sendall(b"".join(format_send(i, d) for i, d in frames))

    def recv(self, timeout: float | None = 1.0) -> Received | None:
        """Next frame or error frame, None on timeout."""
        deadline = None if timeout is None else time.monotonic() + timeout
        while not self._rx:
            left = None if deadline is None else max(deadline - time.monotonic(), 0.0)
            msg = self._next_message(left)
            if msg is None:
                return None
            rx = parse_received(msg)
            if rx is not None:
                self._rx.append(rx)
        return self._rx.popleft()

    def recv_n(self, n: int, timeout: float = 5.0) -> list[Received]:
        out = []
        deadline = time.monotonic() + timeout
        while len(out) < n:
            rx = self.recv(max(deadline - time.monotonic(), 0.0))
            if rx is None:
                break
            out.append(rx)
        return out

    # ---- control ---------------------------------------------------------
    def stats(self) -> dict:
        reply = self.command("stats")
        if not reply.startswith("stats "):
            raise SimCanError(f"unexpected reply {reply!r}")
        return json.loads(reply[6:])

    def reset_stats(self) -> None:
        self.command("stats reset")

    def fault(self, **settings: float) -> None:
        self.command("fault " + " ".join(f"{k} {v}" for k, v in settings.items()))

    def babble(self, can_id: int, rate_hz: float, dlc: int = 8) -> None:
        self.command(f"babble {can_id:03X} {rate_hz} {dlc}")

    def babble_off(self) -> None:
        self.command("babble off")

    def bus_off(self, node: str, recovery_ms: float | None = None) -> None:
        self.command(f"busoff {node}" + ("" if recovery_ms is None else f" {recovery_ms}"))

    def recover(self, node: str) -> None:
        self.command(f"recover {node}")


def server_reachable(
    host: str = "127.0.0.1", port: int = DEFAULT_PORT, timeout: float = 0.5
) -> bool:
    """True if a sim_can (or socketcand) server answers with its greeting.

    python-can's socketcand client retries a refused connection in a busy
    loop for 10 s before giving up; call this first for a quick, clear error.
    """
    try:
        with socket.create_connection((host, port), timeout=timeout) as s:
            s.settimeout(timeout)
            return s.recv(16).startswith(b"< hi >")
    except OSError:
        return False


def format_send(can_id: int, data: bytes = b"", extended: bool = False) -> bytes:
    ident = f"{can_id:08X}" if extended else f"{can_id:03X}"
    body = " ".join(f"{b:02X}" for b in data)
    return f"< send {ident} {len(data):X} {body} >".encode()
