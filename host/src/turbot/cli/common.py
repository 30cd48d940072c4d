"""What the unit-facing commands share: connecting, progress, units."""

from __future__ import annotations

import argparse
import contextlib
import math
import sys
from collections.abc import Iterator

from turbot.bus import add_bus_arguments, open_bus_from_args
from turbot.exitcodes import ExitCode, UserError
from turbot.supervisor import Supervisor


def add_unit_arguments(p: argparse.ArgumentParser) -> None:
    add_bus_arguments(p)
    p.add_argument("--timeout", type=float, default=2.0, help="seconds to wait for the unit")


@contextlib.contextmanager
def connected(args: argparse.Namespace, passive: bool = False) -> Iterator[Supervisor]:
    """A started supervisor on the unit; ``passive`` sends nothing at all.

    A commanding host heartbeats with its own session id, and the unit treats
    a new session while ENABLED as the old host lost (HOST_LOST): monitors
    (status) must therefore stay passive, so they can watch a streaming host.
    """
    if not 1 <= args.node_id <= 63:
        raise UserError(f"--node-id {args.node_id} outside 1..63", ExitCode.USAGE)
    bus = open_bus_from_args(args)
    sup = Supervisor(bus, node_id=args.node_id, heartbeat_hz=0.0 if passive else 10.0)
    try:
        sup.start()
        sup.wait_for_unit(args.timeout)
        yield sup
    finally:
        sup.close()
        bus.shutdown()


def progress_bar(fraction: float, width: int = 24) -> str:
    fraction = 0.0 if not math.isfinite(fraction) else min(max(fraction, 0.0), 1.0)
    full = round(fraction * width)
    return "[" + "#" * full + "." * (width - full) + f"] {100 * fraction:5.1f}%"


def tty() -> bool:
    return sys.stdout.isatty()
