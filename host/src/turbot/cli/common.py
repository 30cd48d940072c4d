"""What the unit-facing commands share: connecting, progress, units."""

from __future__ import annotations

import argparse
import contextlib
import math
import sys
from collections.abc import Iterator
from typing import TYPE_CHECKING

from turbot.bus import add_bus_arguments, open_bus_from_args
from turbot.exitcodes import ExitCode, UserError
from turbot.realtime import DEFAULT_PRIORITY, request_fifo

if TYPE_CHECKING:
    from turbot.supervisor import Supervisor


def add_unit_arguments(p: argparse.ArgumentParser) -> None:
    add_bus_arguments(p)
    p.add_argument("--timeout", type=float, default=2.0, help="seconds to wait for the unit")
    add_realtime_argument(p)


def add_realtime_argument(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--rt-priority",
        type=int,
        default=None,
        metavar="P",
        help=f"SCHED_FIFO priority of a commanding host, 0 = none "
        f"(default {DEFAULT_PRIORITY}, quietly skipped where not permitted)",
    )


@contextlib.contextmanager
def connected(
    args: argparse.Namespace, passive: bool = False, moves: bool = False
) -> Iterator[Supervisor]:
    """A started supervisor on the unit; ``passive`` sends nothing at all.

    A commanding host heartbeats with its own session id, and the unit treats
    a new session while ENABLED as the old host lost (HOST_LOST): monitors
    (status) must therefore stay passive, so they can watch a streaming host.
    A command that ``moves`` the unit (home, jog, move, track, calibrate)
    first checks that the unit was built from this host's profile and
    parameter table (Supervisor.check_identity; ProfileMismatch, exit code 8).
    """
    from turbot.supervisor import Supervisor  # numpy, cantools: only once a unit is wanted

    timeout = getattr(args, "timeout", 1.0)
    if not (math.isfinite(timeout) and timeout > 0):
        raise UserError(f"--timeout {timeout:g}: seconds, greater than 0", ExitCode.USAGE)
    if not 1 <= args.node_id <= 63:
        raise UserError(f"--node-id {args.node_id} outside 1..63", ExitCode.USAGE)
    realtime(getattr(args, "rt_priority", None), apply=not passive)
    bus = open_bus_from_args(args)
    sup = Supervisor(bus, node_id=args.node_id, heartbeat_hz=0.0 if passive else 10.0)
    try:
        sup.start()
        sup.wait_for_unit(args.timeout)
        if moves:
            sup.check_identity()
        yield sup
    finally:
        sup.close()
        bus.shutdown()


def realtime(priority: int | None, apply: bool = True) -> None:
    """SCHED_FIFO for a commanding host, before its threads start (they inherit it).

    None asks for the default and says nothing where it is not permitted; an
    explicit priority that is refused gets one warning line.
    """
    if priority is not None and not 0 <= priority <= 99:
        raise UserError(f"--rt-priority {priority} outside 0..99", ExitCode.USAGE)
    if not apply:  # a passive monitor stays SCHED_OTHER
        return
    wanted = DEFAULT_PRIORITY if priority is None else priority
    if not request_fifo(wanted) and priority:
        print(
            f"turbot: warning: SCHED_FIFO {priority} not permitted: streaming may be late "
            "on a loaded machine",
            file=sys.stderr,
        )


def progress_bar(fraction: float, width: int = 24) -> str:
    fraction = 0.0 if not math.isfinite(fraction) else min(max(fraction, 0.0), 1.0)
    full = round(fraction * width)
    return "[" + "#" * full + "." * (width - full) + f"] {100 * fraction:5.1f}%"


def tty() -> bool:
    return sys.stdout.isatty()
