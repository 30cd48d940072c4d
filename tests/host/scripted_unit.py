"""A scripted unit on python-can's virtual bus for the supervisor's tests:
it heartbeats READY every 50 ms and hands every other frame to ``answer``."""

from __future__ import annotations

import threading
import time

import can
from turbot.protocol import Codec


class ScriptedUnit:
    def __init__(self, channel: str) -> None:
        self.bus = can.Bus(interface="virtual", channel=channel)
        self.codec = Codec()
        self.silent = False  # no heartbeat, no answers: a unit that is not there
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._loop, daemon=True)

    def start(self) -> ScriptedUnit:
        self.thread.start()
        return self

    def send(self, name: str, signals: dict) -> None:
        frame_id, data = self.codec.encode(name, signals)
        self.bus.send(can.Message(arbitration_id=frame_id, data=data, is_extended_id=False))

    def answer(self, msg: can.Message, name: str, signals: dict) -> None:
        """Override: one received frame, decoded."""

    def _loop(self) -> None:
        last_hb = 0.0
        while not self.stop.is_set():
            if not self.silent and time.monotonic() - last_hb > 0.05:
                self.send(
                    "UNIT_HEARTBEAT",
                    {
                        "state": 3,
                        "fault_code": 0,
                        "homed_mask": 1023,
                        "latched_faults": 0,
                        "uptime_s": 1.0,
                    },
                )
                last_hb = time.monotonic()
            msg = self.bus.recv(timeout=0.01)
            if msg is None or self.silent:
                continue
            d = self.codec.decode(msg.arbitration_id, bytes(msg.data))
            self.answer(msg, d.name, d.signals)

    def close(self) -> None:
        self.stop.set()
        if self.thread.is_alive():
            self.thread.join()
        self.bus.shutdown()
