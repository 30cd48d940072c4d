"""`turbot sim`: run the simulated unit (sim bus + turbot-fw) until Ctrl-C."""

from __future__ import annotations

import argparse
import time

from turbot.exitcodes import ExitCode, UserError
from turbot.simulation import SimulatedUnit


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("sim", help="start the simulated unit and print how to reach it")
    p.add_argument("--node-id", type=int, default=1)
    p.add_argument("--seed", type=int, default=1, help="plant model seed")
    p.add_argument("--params", help="parameter store file (kept across runs)")
    p.add_argument("--duration", type=float, help="stop after this many seconds")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    with SimulatedUnit(args.node_id, args.seed, args.params) as unit:
        print("simulated unit running; reach it with the python-can options")
        print(f"  turbot status {unit.cli_options()} --node-id {args.node_id}")
        print("or, for every command of this shell:")
        print(f"  {unit.env_exports()}")
        print("Ctrl-C stops it.", flush=True)
        start = time.monotonic()
        try:
            while unit.alive():
                if args.duration is not None and time.monotonic() - start > args.duration:
                    break
                time.sleep(0.1)
        except KeyboardInterrupt:
            print("stopping")
        if not unit.alive() and args.duration is None:
            raise UserError("turbot-fw exited unexpectedly", ExitCode.FAILED)
    return int(ExitCode.OK)
