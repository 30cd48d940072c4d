"""The TURBot unit's protocol files, as package data, and the project version.

    turbot.dbc            every CAN frame (the firmware's C codec and the host's
                          cantools codec are both generated from it)
    turbot_profile.toml   the physical actuation profile
    parameters.toml       the runtime parameter table and the identity entries
    VERSION               the project's one version (MAJOR.MINOR.PATCH)

The firmware's generator (firmware/tools/gen_config.py) and the host package
(`turbot`) read these files through this package, so neither holds a copy of
a number, and neither needs the other. `turbot_protocol.table` expands the
parameter table and computes the identity values the unit reports.
"""

from __future__ import annotations

from pathlib import Path

DIRECTORY = Path(__file__).resolve().parent
DBC = "turbot.dbc"
PROFILE = "turbot_profile.toml"
PARAMETERS = "parameters.toml"
FILES = (DBC, PROFILE, PARAMETERS)

__version__ = (DIRECTORY / "VERSION").read_text(encoding="ascii").strip()


def path(name: str, directory: Path | None = None) -> Path:
    """One of FILES, in ``directory`` (default: this package's own copy)."""
    if name not in FILES:
        raise ValueError(f"{name!r} is not a protocol file ({', '.join(FILES)})")
    return (directory or DIRECTORY) / name


def load_toml(name: str, directory: Path | None = None) -> dict[str, object]:
    """A protocol TOML file (PROFILE or PARAMETERS), parsed."""
    import tomllib

    return tomllib.loads(path(name, directory).read_text(encoding="utf-8"))


def load_profile(directory: Path | None = None) -> dict[str, object]:
    return load_toml(PROFILE, directory)


def load_parameter_table(directory: Path | None = None) -> dict[str, object]:
    return load_toml(PARAMETERS, directory)
