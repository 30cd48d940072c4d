"""`turbot move FILE | --builtin NAME`: stream a configuration trajectory."""

from __future__ import annotations

import argparse

from turbot.cli.common import add_unit_arguments, connected
from turbot.cli.motion import (
    enabled,
    measured_configuration,
    read_rules,
    stop_on_interrupt,
    stream,
)
from turbot.exitcodes import ExitCode, UserError
from turbot.tracking import compare
from turbot.trajectories import BUILTIN, TrajectoryError, check, load


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("move", help="stream a configuration-space trajectory (CSV/JSON)")
    add_unit_arguments(p)
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("file", nargs="?", help="trajectory file (format: turbot.trajectories)")
    src.add_argument("--builtin", choices=sorted(BUILTIN), help="a built-in trajectory")
    p.add_argument("--rate", type=float, default=250.0, help="streaming rate, 125-500 Hz")
    p.add_argument(
        "--no-check",
        action="store_true",
        help="skip the host's soft-limit and sheath pre-check (the unit still checks)",
    )
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    if not 125.0 <= args.rate <= 500.0:
        raise UserError(f"--rate {args.rate:g} outside 125-500 Hz", ExitCode.USAGE)
    try:
        traj = BUILTIN[args.builtin]() if args.builtin else load(args.file)
    except TrajectoryError as exc:
        raise UserError(str(exc), ExitCode.FILE_ERROR) from None
    if not args.no_check:
        try:
            check(traj)
        except TrajectoryError as exc:
            raise UserError(f"not moving: {exc}", ExitCode.USAGE) from None
    with connected(args, moves=True) as sup:
        start = measured_configuration(sup)
        rules = read_rules(sup, traj.psi, start)
        # A unit held on a soft limit reads a hair beyond it: start inside.
        full = traj.prepend_ramp(rules.inside(start))
        if not args.no_check:
            # The whole stream, from where the unit is, against the unit's own rules.
            rules.check_trajectory(full)
        with enabled(sup), stop_on_interrupt(sup):
            print(f"streaming {full.duration_s:.1f} s at {args.rate:g} Hz", flush=True)
            streamer = stream(sup, full, args.rate, rules=rules)
        stats = compare(streamer.sent_t, streamer.sent_psi, sup.telemetry)
        s = streamer.stats
        print(
            f"sent {s.sent} groups, missed deadlines {s.missed_deadlines}, "
            f"lateness p99 {s.lateness_p99_ms():.2f} ms"
        )
        print("\n".join(stats.lines()))
    return int(ExitCode.OK)
