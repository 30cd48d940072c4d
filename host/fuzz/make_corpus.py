"""Write the atheris seed corpus (host/fuzz/corpus/<harness>/), deterministically.

    PYTHONPATH=host/src python3 host/fuzz/make_corpus.py

Seeds are valid inputs, so the fuzzers start past the first checks: every DBC
frame (for node 1, command frames E2E-protected), a valid master packet, a
parameter dump, a trajectory in both formats and a candump log.
"""

from __future__ import annotations

import hashlib
import json
import shutil
from pathlib import Path

import numpy as np
from turbot.control.sources import MasterSample
from turbot.control.udp_master import pack_master_packet
from turbot.protocol import Codec, is_command

CORPUS = Path(__file__).resolve().parent / "corpus"


def _frames() -> list[tuple[int, bytes]]:
    codec = Codec()
    out = []
    for m in codec.db.messages:
        values = {}
        for s in m.signals:
            if s.name in ("crc", "counter") and is_command(m):
                continue
            lo = s.minimum if s.minimum is not None else 0
            hi = s.maximum if s.maximum is not None else 0
            values[s.name] = lo if lo >= 0 or hi < 0 else 0
            if s.choices:
                values[s.name] = min(int(k) for k in s.choices)
        counter = 5 if is_command(m) else None
        out.append(codec.encode(m.name, values, counter=counter))
    return out


def _write(harness: str, blobs: list[bytes]) -> None:
    d = CORPUS / harness
    shutil.rmtree(d, ignore_errors=True)
    d.mkdir(parents=True)
    for b in blobs:
        (d / hashlib.sha1(b).hexdigest()[:16]).write_bytes(b)


def main() -> None:
    frames = _frames()
    le = lambda fid: bytes((fid & 0xFF, fid >> 8))  # noqa: E731
    _write("codec", [le(fid) + bytes((1,)) + data for fid, data in frames])
    _write("supervisor", [le(fid | 0x800) + data for fid, data in frames])
    sample = MasterSample(
        seq=7,
        t_s=1.5,
        position_mm=np.array([1.0, -2.0, 3.0]),
        quaternion_wxyz=np.array([1.0, 0.0, 0.0, 0.0]),
        gripper_closed=True,
        gripper_angle_rad=0.1,
    )
    packet = pack_master_packet(sample)
    _write("udp_master", [b"\x00" + packet, b"\x01" + packet])
    dump = json.dumps({"pid_kp[0]": 2000.0, "watchdog_timeout_ms": 50, "kappa[2][155]": 1.7})
    csv_text = (
        "# t in s, angles in degrees\n"
        "t_s,theta1_deg,delta1_deg,theta2_deg,delta2_deg,theta3_deg,delta3_deg,q_ins_mm\n"
        "0,90,0,90,0,90,0,0\n1,80,10,85,0,90,0,2.5\n"
    )
    traj_json = json.dumps(
        {
            "points": [
                {"t_s": 0, "psi_deg": [90, 0, 90, 0, 90, 0], "q_ins_mm": 0},
                {"t_s": 1, "psi_deg": [80, 10, 85, 0, 90, 0]},
            ]
        }
    )
    log = "".join(
        f"({1.0 + 0.001 * i:.6f}) simcan0 {fid:03X}#{data.hex().upper()}\n"
        for i, (fid, data) in enumerate(frames)
    )
    _write(
        "files",
        [
            b"\x00" + dump.encode(),
            b"\x01" + csv_text.encode(),
            b"\x02" + traj_json.encode(),
            b"\x03" + log.encode(),
        ],
    )
    for h in ("codec", "supervisor", "udp_master", "files"):
        print(f"{h}: {len(list((CORPUS / h).iterdir()))} seeds")


if __name__ == "__main__":
    main()
