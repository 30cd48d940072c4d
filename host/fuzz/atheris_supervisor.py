"""atheris: Supervisor.handle, what the receive thread calls per frame, without a bus.

Input: bytes 0-1 the identifier (11 bits), the rest the payload. Most
identifiers are steered to this supervisor's node (1) so decoding is reached.
Documented behaviour: handle never raises (an exception would end the
receive thread, and the host would go deaf to the unit); a bad frame is
counted in rx_errors. Invariant: the supervisor's state stays well-formed.
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _harness import instrumented, main

with instrumented():
    from turbot.supervisor import NodeState, Supervisor

# No bus and no threads: handle() is what the receive loop calls.
SUP = Supervisor(bus=None, node_id=1, heartbeat_hz=0.0)  # type: ignore[arg-type]


def test_one_input(data: bytes) -> None:
    if len(data) < 2:
        return
    raw = data[0] | data[1] << 8
    # Bit 11 set: the identifier as given (any node); clear: node 1's frame.
    frame_id = raw & 0x7FF if raw & 0x800 else (raw & 0x7C0) | 1
    SUP.handle(frame_id, data[2:], 0.0)
    assert SUP.status.state is None or isinstance(SUP.status.state, NodeState)
    # Bounded memory: faults and refusals grow per frame, trim like a long session.
    if len(SUP.faults) > 1000:
        SUP.faults.clear()
    if len(SUP.refusals) > 1000:
        SUP.refusals.clear()


if __name__ == "__main__":
    main(test_one_input)
