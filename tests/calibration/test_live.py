"""The same calibration against a live unit: the Supervisor over a python-can bus,
setpoints streamed in real time, the configuration from a UDP tracker stream.

The "live unit" is the lockstep SIL run in real time behind python-can's virtual
bus (a thread steps it to the wall clock and forwards its frames both ways) and
publishing its plant truth as tracker packets at 100 Hz: the unit sees the same
frames as from a real host, the host the same bus and tracker as on a bench.
"""

from __future__ import annotations

import math
import socket
import threading
import time
import uuid

import calib_support as cs
import can
import numpy as np
import pytest
from turbot import operations as ops
from turbot.calibration import kappa as kp
from turbot.calibration import params_io, session
from turbot.calibration import tracker as tk
from turbot.calibration.compensator import MODE_SMOOTH
from turbot.calibration.motion import MotionLimits
from turbot.profile import joint_profile, param_by_name
from turbot.supervisor import NodeState, Supervisor

CFG = kp.KappaConfig(segments=(1,), theta_step_deg=30.0, delta_step_deg=360.0)
FAST = MotionLimits(
    bend_rate_rad_s=math.radians(90.0), staging_rad=math.radians(20.0), settle_s=0.1
)


class RealTimeSil(threading.Thread):
    def __init__(self, unit, channel: str, tracker_port: int) -> None:
        super().__init__(daemon=True)
        self.unit = unit
        self.bus = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
        self.udp = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.dest = ("127.0.0.1", tracker_port)
        self.stop = threading.Event()
        self.late_ms_max = 0.0

    def run(self) -> None:
        u = self.unit
        t0, tick0, seq = time.monotonic(), u.ticks, 0
        next_track = u.ticks
        while not self.stop.is_set():
            while (msg := self.bus.recv(timeout=0)) is not None:
                u.inject(msg.arbitration_id, bytes(msg.data))
            due = tick0 + int((time.monotonic() - t0) * 1000.0) - u.ticks
            if due > 20:  # this thread stalled: the unit pauses, it does not jump
                tick0 -= due - 1
                due = 1
            self.late_ms_max = max(self.late_ms_max, float(due))
            if due > 0:
                u.step(min(due, 4), chunk=4)
                for f in u.recv():
                    self.bus.send(
                        can.Message(arbitration_id=f.id, data=f.data, is_extended_id=False)
                    )
            if u.ticks >= next_track:
                psi = u.true_configuration()[:6]
                self.udp.sendto(tk.pack_tracker_packet(seq, u.time_s, psi), self.dest)
                seq += 1
                next_track += 10
            time.sleep(0.0003)
        self.bus.shutdown()
        self.udp.close()


def compensated_unit(preop_params: dict[str, float] | None = None):
    """Homed, with the plant's own backlash compensated (written through the C
    ABI, not CAN: the live host must be the first to send commands, as a
    freshly started host would be: the unit keeps each command stream's
    counter and a second host's restart from 0 would read as stale).
    preop_params are written before homing: safety parameters (timeouts,
    gains, ...) are refused while the drives are on."""
    rig = cs.homed(seed=8, preop_params=preop_params)
    u = rig.unit
    for j in range(9):
        hg = 0.5 * joint_profile(j)["backlash_mm"]
        for fam, v in (
            ("backlash_a1_per_mm", 300.0),
            ("backlash_a2_per_mm", 300.0),
            ("backlash_a3_per_mm", 300.0),
            ("backlash_a4_per_mm", 300.0),
            ("backlash_mode", float(MODE_SMOOTH)),
        ):
            assert u.write_param(u.param_index(param_by_name(f"{fam}[{j}]").id), v) == 0
        for k in range(1, 21):  # in ramps, like params_io does it: no step of the command
            for fam in ("backlash_lambda_pos_mm", "backlash_lambda_neg_mm"):
                assert (
                    u.write_param(u.param_index(param_by_name(f"{fam}[{j}]").id), hg * k / 20) == 0
                )
            rig.ms(12)
    assert u.state == "READY", u.faults()
    sup, tracker = cs.sup_and_tracker(rig)
    return rig, sup, tracker


@pytest.fixture(scope="module")
def lockstep(tmp_path_factory):
    _rig, sup, tracker = compensated_unit()
    res = session.calibrate_kappa(
        sup, tracker, CFG, tmp_path_factory.mktemp("ls") / "b.json", limits=FAST
    )
    return res


def test_live_calibration_matches_the_lockstep_one(lockstep, tmp_path) -> None:
    # This machine is shared: a real-time host can stall for tens of ms. The
    # watchdogs are not what is tested here, so give them room.
    rig, _sup, _tr = compensated_unit(
        {"watchdog_timeout_ms": 500.0, "host_heartbeat_timeout_ms": 3000.0}
    )
    rig.close()  # the live host below is the unit's only host from here on
    u = rig.unit
    channel = f"k2-{uuid.uuid4().hex[:8]}"
    u.recv()  # what the unit sent while homing in lockstep is history
    with tk.UdpTracker(0, "127.0.0.1") as tracker:
        live = RealTimeSil(u, channel, tracker.port)
        live.start()
        host_bus = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
        sup = Supervisor(host_bus, node_id=1)
        try:
            sup.start()
            sup.wait_for_unit(2.0)
            sup.wait_state([NodeState.READY], 2.0)
            t0 = time.monotonic()
            try:
                res = session.calibrate_kappa(
                    sup, tracker, CFG, tmp_path / "backup.json", limits=FAST
                )
            except Exception:
                print("live unit faults:", [f.words() for f in sup.faults], "lag", live.late_ms_max)
                raise
            wall = time.monotonic() - t0
            written = np.array([ops.read_param(sup, n) for n in params_io.kappa_names(1)])
        finally:
            sup.close()
            host_bus.shutdown()
            live.stop.set()
            live.join(2.0)
    (got,), (want,) = res.segments, lockstep.segments
    # Same algorithm, same plant; real-time streaming and a 100 Hz tracker
    # (10 ms old at worst) instead of lockstep: the gains agree to 0.2 %.
    assert np.allclose(got.measured_mm, want.measured_mm, rtol=2e-3)
    assert np.allclose(written, got.firmware_mm.reshape(-1), atol=1e-6)
    assert max(k.iterations for k in got.knots) <= CFG.max_iterations
    print(
        f"live calibration of 2 knots: {wall:.1f} s wall, SIL lag at most {live.late_ms_max:.0f} ms"
    )
