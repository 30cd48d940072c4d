"""Motion helpers shared by jog, move and demo (they live in turbot.operations)."""

from __future__ import annotations

from turbot.operations import (
    HEARTBEAT_STALE_S,
    enabled,
    end_stream,
    measured_configuration,
    silent_unit_message,
    stream,
)

__all__ = [
    "HEARTBEAT_STALE_S",
    "enabled",
    "end_stream",
    "measured_configuration",
    "silent_unit_message",
    "stream",
]
