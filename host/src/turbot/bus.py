"""Opening a python-can bus from CLI options, with clear errors.

Every command works over any python-can interface: `--interface/--channel`
name it, and python-can's own configuration file and environment
(``CAN_INTERFACE``, ``CAN_CHANNEL``, ``~/.canrc``) are the defaults.
"""

from __future__ import annotations

import argparse
from typing import Any

import can

from turbot.exitcodes import ExitCode, UserError


def add_bus_arguments(parser: argparse.ArgumentParser) -> None:
    g = parser.add_argument_group("bus")
    g.add_argument("-i", "--interface", help="python-can interface (default: python-can config)")
    g.add_argument("-c", "--channel", help="channel, e.g. vcan0 (default: python-can config)")
    g.add_argument(
        "--bus-arg",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="extra python-can bus argument (repeatable), e.g. host=127.0.0.1",
    )
    g.add_argument("--node-id", type=int, default=1, help="unit node id, 1-63 (default 1)")


def _parse_extra(items: list[str]) -> dict[str, Any]:
    extra: dict[str, Any] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise UserError(f"--bus-arg {item!r} is not KEY=VALUE", ExitCode.USAGE)
        extra[key] = int(value) if value.isdigit() else value
    return extra


def open_bus(interface: str | None = None, channel: str | None = None, **kwargs: Any) -> can.BusABC:
    """A python-can bus; a bus that is not there raises UserError(NO_BUS)."""
    config: dict[str, Any] = dict(kwargs)
    if interface:
        config["interface"] = interface
    if channel:
        config["channel"] = channel
    try:
        return can.Bus(**config)
    except (can.CanError, OSError, ValueError, ImportError) as exc:
        where = " ".join(f"{k}={v}" for k, v in config.items()) or "python-can defaults"
        raise UserError(f"cannot open the CAN bus ({where}): {exc}", ExitCode.NO_BUS) from None


def open_bus_from_args(args: argparse.Namespace) -> can.BusABC:
    return open_bus(args.interface, args.channel, **_parse_extra(args.bus_arg))
