"""`turbot jog`: one joint, one segment in configuration space, or the insertion."""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from turbot.cli.common import add_unit_arguments, connected
from turbot.cli.motion import enabled, measured_configuration, stream
from turbot.exitcodes import ExitCode, UserError
from turbot.profile import INSERTION_JOINT, JOINT_NAMES, joint_limits_mm, joint_profile
from turbot.supervisor import Supervisor, UnitFault
from turbot.trajectories import Trajectory

ARRIVAL_TOL_MM = 0.002  # ~1.5x the 0.0013 mm joint resolution of Table 4.1


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("jog", help="move one joint, one segment, or the insertion stage")
    add_unit_arguments(p)
    what = p.add_mutually_exclusive_group(required=True)
    what.add_argument("--joint", type=int, help="joint index 0-8 (backbones) or 9 (insertion)")
    what.add_argument("--segment", type=int, choices=(1, 2, 3), help="segment to bend")
    what.add_argument("--insertion", type=float, metavar="MM", help="insertion target, mm")
    p.add_argument("--by", type=float, metavar="MM", help="relative move of --joint")
    p.add_argument("--to", type=float, metavar="MM", help="absolute target of --joint")
    p.add_argument("--theta", type=float, metavar="DEG", help="bending angle (90 = straight)")
    p.add_argument("--delta", type=float, metavar="DEG", default=None, help="bending plane")
    p.add_argument("--speed", type=float, metavar="MM_S", help="joint speed (default: half max)")
    p.add_argument("--rate", type=float, default=250.0, help="streaming rate for --segment, Hz")
    p.add_argument("--keep-enabled", action="store_true", help="stay ENABLED after a joint jog")
    p.set_defaults(handler=run)


def jog_joint(sup: Supervisor, joint: int, target_mm: float, speed_mm_s: float | None) -> float:
    """Jog one joint with the unit's trapezoidal profile; returns the final error in mm."""
    lo, hi = joint_limits_mm(joint)
    if not lo <= target_mm <= hi:
        raise UserError(
            f"{JOINT_NAMES[joint]} target {target_mm:g} mm outside its soft limits "
            f"[{lo:g}, {hi:g}] mm",
            ExitCode.USAGE,
        )
    vmax = float(joint_profile(joint)["max_speed_mm_s"])
    speed = vmax / 2 if speed_mm_s is None else speed_mm_s
    if not 0 < speed <= vmax:
        raise UserError(f"--speed {speed:g} outside (0, {vmax:g}] mm/s", ExitCode.USAGE)
    sup.command(
        "JOINT_SETPOINT",
        {"joint_index": joint, "target_mm": target_mm, "speed_limit_mm_s": speed},
        what=f"jog {JOINT_NAMES[joint]}",
    )
    t = sup.telemetry
    start_mm = float(t.latest_position_mm[joint])
    budget_s = abs(target_mm - start_mm) / speed + 2.0
    ok = sup.wait_for(
        lambda: (
            bool(t.latest_flags[joint].get("target_reached"))
            and abs(t.latest_position_mm[joint] - target_mm) < ARRIVAL_TOL_MM
        ),
        budget_s,
    )
    error = float(t.latest_position_mm[joint] - target_mm)
    if not ok:
        raise UnitFault(
            f"{JOINT_NAMES[joint]} did not arrive within {budget_s:.1f} s "
            f"(error {error * 1e3:.1f} um, unit {sup.state_name()})"
        )
    return error


def run(args: argparse.Namespace) -> int:
    with connected(args, moves=True) as sup:
        if args.joint is not None or args.insertion is not None:
            joint = INSERTION_JOINT if args.insertion is not None else args.joint
            if not 0 <= joint <= INSERTION_JOINT:
                raise UserError(f"--joint {joint}: joints are 0-9", ExitCode.USAGE)
            if args.insertion is None and (args.by is None) == (args.to is None):
                raise UserError("--joint needs exactly one of --by or --to", ExitCode.USAGE)
            with enabled(sup, args.keep_enabled):  # refuses first if the unit cannot move
                if args.insertion is not None:
                    target = args.insertion
                elif args.to is not None:
                    target = args.to
                else:
                    t = sup.telemetry
                    if not sup.wait_for(lambda: math.isfinite(t.latest_position_mm[joint]), 1.0):
                        raise UnitFault("no position of that joint from the unit")
                    target = float(t.latest_position_mm[joint]) + args.by
                error = jog_joint(sup, joint, target, args.speed)
            print(f"{JOINT_NAMES[joint]} at {target:.5f} mm, error {error * 1e3:+.2f} um")
            return int(ExitCode.OK)
        if args.theta is None:
            raise UserError("--segment needs --theta (and optionally --delta)", ExitCode.USAGE)
        with enabled(sup):  # a stream ends in READY (see motion.stream)
            start = measured_configuration(sup)
            goal = start.copy()
            i = 2 * (args.segment - 1)
            goal[i] = math.radians(args.theta)
            if args.delta is not None:
                goal[i + 1] = math.radians(args.delta)
            traj = Trajectory(np.array([0.0]), goal[None, :]).prepend_ramp(start, speed_rad_s=0.5)
            stream(sup, traj, args.rate)
            time.sleep(0.3)
            final = measured_configuration(sup)
        err = np.degrees(final[i : i + 2] - goal[i : i + 2])
        print(
            f"segment {args.segment}: theta {math.degrees(final[i]):.3f} deg "
            f"(error {err[0]:+.3f}), delta {math.degrees(final[i + 1]):.3f} deg "
            f"(error {err[1]:+.3f})"
        )
    return int(ExitCode.OK)
