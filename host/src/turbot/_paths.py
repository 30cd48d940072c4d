"""Where the shared protocol files and the repository checkout are.

The host reads the very files the firmware build generates its code from
(turbot.dbc, turbot_profile.toml, parameters.toml): the protocol package
(turbot_protocol) carries them, so no layout or number is copied into this
package and an installed `turbot` finds them wherever it runs from.
"""

from __future__ import annotations

import os
from pathlib import Path

import turbot_protocol

from turbot.exitcodes import ExitCode, UserError


class ProtocolFilesMissingError(UserError):
    """The protocol directory could not be found."""

    def __init__(self, message: str) -> None:
        super().__init__(message, ExitCode.FILE_ERROR)


class CheckoutMissingError(UserError):
    """A command that needs the repository checkout ran without one."""

    def __init__(self, message: str) -> None:
        super().__init__(message, ExitCode.FILE_ERROR)


def protocol_dir() -> Path:
    """The protocol files: $TURBOT_PROTOCOL_DIR, else the protocol package's."""
    env = os.environ.get("TURBOT_PROTOCOL_DIR")
    path = Path(env) if env else turbot_protocol.DIRECTORY
    if not (path / turbot_protocol.DBC).is_file():
        where = f"TURBOT_PROTOCOL_DIR={env}" if env else f"the turbot_protocol package ({path})"
        raise ProtocolFilesMissingError(f"{where} has no {turbot_protocol.DBC}")
    return path


def _is_checkout(path: Path) -> bool:
    return (path / "protocol" / turbot_protocol.DBC).is_file() and (
        path / "firmware" / "CMakeLists.txt"
    ).is_file()


def repo_root() -> Path:
    """The repository checkout (firmware sources, build trees, tools).

    The checkout the protocol package is installed from (an editable install),
    else the first checkout at or above the working directory. Only the
    developer commands (the benchmarks, the firmware harnesses) need one.
    """
    candidates = [turbot_protocol.DIRECTORY.parent]
    cwd = Path.cwd().resolve()
    candidates += [cwd, *cwd.parents]
    for c in candidates:
        if _is_checkout(c):
            return c
    raise CheckoutMissingError(
        "this needs a TURBot repository checkout: run it from one, "
        "or install the packages from one (./dev.sh)"
    )
