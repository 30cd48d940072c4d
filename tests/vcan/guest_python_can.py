"""python-can (socketcan backend) round trip of a DBC frame on a real vcan0.

Encodes UNIT_HEARTBEAT from protocol/turbot.dbc with cantools, sends it on one
python-can Bus and receives it on another, then decodes it again. Writes
{"arbitration_id", "data", "decoded"} as JSON to --out and prints it.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import can
import cantools

REPO = Path(__file__).resolve().parents[2]
HEARTBEAT = {
    "state": "READY",
    "fault_code": "OK",
    "homed_mask": 0x3FF,
    "latched_faults": 0,
    "uptime_s": 1234.56,
}


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--channel", default="vcan0")
    parser.add_argument("--out", required=True)
    args = parser.parse_args()

    db = cantools.database.load_file(REPO / "protocol" / "turbot.dbc")
    msg = db.get_message_by_name("UNIT_HEARTBEAT")
    data = msg.encode(HEARTBEAT)
    with (
        can.Bus(interface="socketcan", channel=args.channel) as rx,
        can.Bus(interface="socketcan", channel=args.channel) as tx,
    ):
        tx.send(can.Message(arbitration_id=msg.frame_id, data=data, is_extended_id=False))
        got = rx.recv(timeout=5.0)
    if got is None:
        print("no frame received within 5 s", file=sys.stderr)
        return 1
    decoded = db.decode_message(got.arbitration_id, got.data, decode_choices=True)
    result = {
        "arbitration_id": got.arbitration_id,
        "is_extended_id": got.is_extended_id,
        "data": got.data.hex(),
        "decoded": {k: str(v) if not isinstance(v, int | float) else v for k, v in decoded.items()},
    }
    text = json.dumps(result)
    print(text, flush=True)
    Path(args.out).write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
