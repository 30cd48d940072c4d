"""The `turbot` command line.

Each subcommand lives in its own module with ``register(subparsers)`` adding
its parser and a ``run(args) -> int`` handler. User errors (a missing bus, a
silent unit, a refused command, an unreadable file, a bad value) print one
line on stderr and exit with a code from :mod:`turbot.exitcodes`; only a
bug shows a traceback.
"""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Sequence

from turbot import __version__
from turbot.cli import (
    bench_cmd,
    budget_cmd,
    calibrate_cmd,
    config_cmd,
    demo_cmd,
    home_cmd,
    jog_cmd,
    move_cmd,
    node_cmd,
    plot_cmd,
    record_cmd,
    sim_cmd,
    status_cmd,
    track_cmd,
)
from turbot.exitcodes import ExitCode, UserError

COMMANDS = (
    demo_cmd,
    sim_cmd,
    status_cmd,
    home_cmd,
    jog_cmd,
    move_cmd,
    track_cmd,
    node_cmd,
    config_cmd,
    calibrate_cmd,
    record_cmd,
    plot_cmd,
    budget_cmd,
    bench_cmd,
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="turbot",
        description="Host tools for the TURBot 10-DoF actuation unit.",
    )
    parser.add_argument("--version", action="version", version=f"turbot {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for module in COMMANDS:
        module.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    # python-can's socketcand client warns whenever a TCP read splits a message;
    # that is transport noise, not news for the person at the CLI.
    logging.getLogger("can.interfaces.socketcand").setLevel(logging.ERROR)
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.handler(args))
    except UserError as exc:
        print(f"turbot {args.command}: {exc}", file=sys.stderr)
        return int(exc.code)
    except KeyboardInterrupt:
        print(f"turbot {args.command}: interrupted", file=sys.stderr)
        return int(ExitCode.INTERRUPTED)


if __name__ == "__main__":
    sys.exit(main())
