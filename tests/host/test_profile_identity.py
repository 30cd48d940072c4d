"""The identity values the host checks a unit against (turbot.profile): the
profile and parameter-table digests follow the values, not the text, and the
firmware version has one source."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest
import turbot
import turbot_protocol
from turbot._paths import protocol_dir, repo_root
from turbot.profile import (
    build_identity,
    digest24,
    param_table_digest,
    profile_digest,
    version_number,
    version_text,
)

PROFILE_TEXT = (protocol_dir() / "turbot_profile.toml").read_text()
TABLE_TEXT = (protocol_dir() / "parameters.toml").read_text()


def load(path: Path) -> dict:
    return tomllib.loads(path.read_text())


def test_profile_digest_follows_values_not_comments(tmp_path: Path) -> None:
    base = profile_digest(tomllib.loads(PROFILE_TEXT))
    assert 0 <= base < 1 << 24

    commented = tmp_path / "commented.toml"
    commented.write_text(
        "# a new first comment\n\n"
        + PROFILE_TEXT.replace(
            "pitch_radius_mm = 1.725                   # seed Eq. 4.1, r = 1.725 mm",
            "pitch_radius_mm   =   1.725   # the same value, another comment",
        )
    )
    assert commented.read_text() != PROFILE_TEXT
    assert profile_digest(load(commented)) == base

    # An integer written as a float is the same value (the generator makes
    # both the same float); so is a reordered table.
    as_float = tmp_path / "as_float.toml"
    as_float.write_text(PROFILE_TEXT.replace("tick_hz = 1000 ", "tick_hz = 1000.0 ", 1))
    assert as_float.read_text() != PROFILE_TEXT
    assert profile_digest(load(as_float)) == base

    changed = tmp_path / "changed.toml"
    changed.write_text(PROFILE_TEXT.replace("pitch_radius_mm = 1.725", "pitch_radius_mm = 1.726"))
    assert changed.read_text() != PROFILE_TEXT
    assert profile_digest(load(changed)) != base

    one_joint = tmp_path / "one_joint.toml"  # a single joint group's value
    text = PROFILE_TEXT
    i = text.index("[joint.seg3]")
    j = text.index("stroke_mm = ", i)
    k = text.index("\n", j)
    one_joint.write_text(text[:j] + "stroke_mm = 4.8" + text[k:])
    assert profile_digest(load(one_joint)) != base


def test_digest_is_order_independent_and_sensitive() -> None:
    assert digest24({"a": 1, "b": [1.0, 2.0]}) == digest24({"b": [1, 2], "a": 1.0})
    assert digest24({"a": 1, "b": [1.0, 2.0]}) != digest24({"a": 1, "b": [2.0, 1.0]})
    assert digest24({"a": True}) != digest24({"a": 1})
    assert digest24({"a": "x"}) != digest24({"a": "y"})


def test_param_table_digest_follows_ids_ranges_defaults_not_docs(tmp_path: Path) -> None:
    profile = tomllib.loads(PROFILE_TEXT)
    base = param_table_digest(profile, tomllib.loads(TABLE_TEXT))

    doc = TABLE_TEXT.replace('doc = "UNIT_DIAG period."', 'doc = "Period of UNIT_DIAG."')
    assert doc != TABLE_TEXT
    assert param_table_digest(profile, tomllib.loads(doc)) == base

    for old, new in [
        (
            'name = "diag_period_ms"\nid = 0x006\nmin = 10\n',
            'name = "diag_period_ms"\nid = 0x006\nmin = 11\n',
        ),
        ('name = "diag_period_ms"\nid = 0x006', 'name = "diag_period_ms"\nid = 0x007'),
        ('name = "diag_period_ms"', 'name = "diag_period"'),
        (
            'default = 300.0\nunit = "1/mm"\ndoc = "a_1',
            'default = 301.0\nunit = "1/mm"\ndoc = "a_1',
        ),
    ]:
        assert old in TABLE_TEXT, old
        edited = tomllib.loads(TABLE_TEXT.replace(old, new))
        assert param_table_digest(profile, edited) != base, new

    # A default taken from the profile moves with the profile's value.
    changed = tomllib.loads(
        PROFILE_TEXT.replace("setpoint_watchdog_ms = 50", "setpoint_watchdog_ms = 60")
    )
    assert param_table_digest(changed, tomllib.loads(TABLE_TEXT)) != base


def test_identity_values_are_exact_float32_integers() -> None:
    entries = build_identity(tomllib.loads(PROFILE_TEXT), tomllib.loads(TABLE_TEXT))
    assert [p.name for p in entries][:3] == [
        "firmware_version",
        "profile_digest",
        "param_table_digest",
    ]
    for p in entries:
        assert p.read_only and p.minimum == p.maximum == p.default
        assert 0x0F0 <= p.id <= 0x0FF
        assert p.default == int(p.default) and float(np.float32(p.default)) == p.default
        assert p.doc and p.doc.endswith(".")
        # No value passes the host's own check, not even the one in force.
        with pytest.raises(ValueError, match=f"{p.name} is read-only"):
            p.check(p.default)


def test_identity_table_is_checked(tmp_path: Path) -> None:
    profile = tomllib.loads(PROFILE_TEXT)
    table = tomllib.loads(TABLE_TEXT)
    table["identity"].append({"name": "serial_number", "id": 0x0F3})
    with pytest.raises(ValueError, match="serial_number"):
        build_identity(profile, table)
    table = tomllib.loads(TABLE_TEXT)
    table["identity"][0]["id"] = 0x300  # a free id, but outside the identity range
    with pytest.raises(ValueError, match="outside"):
        build_identity(profile, table)
    table["identity"][0]["id"] = 0x100  # pid_kp[0]'s
    with pytest.raises(ValueError, match="also parameter ids"):
        build_identity(profile, table)


def test_firmware_version_has_one_source() -> None:
    assert version_number("0.1.0") == 100
    assert version_number("1.2.3") == 10203
    assert version_text(10203) == "1.2.3"
    assert version_text(version_number(turbot.__version__)) == turbot.__version__
    for bad in ("1.2", "1.2.3rc1", "1.100.0", "1677.0.0"):
        with pytest.raises(ValueError):
            version_number(bad)
    # protocol/VERSION is the one copy: the protocol package reads it, turbot
    # re-exports it, and every distribution's metadata reads it (host/VERSION
    # and sim_can/VERSION are links to it).
    assert turbot.__version__ == turbot_protocol.__version__
    assert turbot_protocol.__version__ == (repo_root() / "protocol" / "VERSION").read_text().strip()
    for dist in ("protocol", "host", "sim_can"):
        pyproject = tomllib.loads((repo_root() / dist / "pyproject.toml").read_text())
        assert "version" not in pyproject["project"], dist
        assert "version" in pyproject["project"]["dynamic"], dist
        assert pyproject["tool"]["setuptools"]["dynamic"]["version"] == {"file": "VERSION"}, dist
        version_file = repo_root() / dist / "VERSION"
        assert version_file.resolve() == (repo_root() / "protocol" / "VERSION").resolve(), dist
