"""Where the shared protocol and profile files live.

The host reads the very files the firmware build generates its code from
(protocol/turbot.dbc, protocol/turbot_profile.toml, protocol/parameters.toml),
so no layout or number is copied into the package.
"""

from __future__ import annotations

import os
from pathlib import Path


class ProtocolFilesMissingError(RuntimeError):
    """The protocol directory could not be found."""


def protocol_dir() -> Path:
    """The repository's protocol/ directory (override with TURBOT_PROTOCOL_DIR)."""
    env = os.environ.get("TURBOT_PROTOCOL_DIR")
    if env:
        path = Path(env)
        if not (path / "turbot.dbc").is_file():
            raise ProtocolFilesMissingError(f"TURBOT_PROTOCOL_DIR={env} has no turbot.dbc")
        return path
    for parent in Path(__file__).resolve().parents:
        candidate = parent / "protocol" / "turbot.dbc"
        if candidate.is_file():
            return candidate.parent
    raise ProtocolFilesMissingError(
        "cannot find protocol/turbot.dbc above the turbot package; "
        "set TURBOT_PROTOCOL_DIR to the repository's protocol/ directory"
    )


def repo_root() -> Path:
    """The repository root (the parent of protocol/)."""
    return protocol_dir().parent
