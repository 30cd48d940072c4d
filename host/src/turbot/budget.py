"""Classic-CAN bus budget of the unit's periodic traffic, from the DBC.

Rates come from the DBC (``GenMsgCycleTime`` in ms, the ecosystem's
convention, and ``TurbotFramesPerCycle`` for messages sent as a round of
several frames, e.g. ten JOINT_STATUS frames per cycle). Frame lengths are the
worst case with bit stuffing for an 11-bit identifier (Davis, Burns, Bril,
Lukkien 2007, "CAN schedulability analysis: refuted, revisited and revised"):

    bits(n) = 47 + 8 n + floor((34 + 8 n - 1) / 4)

47 fixed bits (SOF..EOF plus 3 bits of intermission) and the worst-case stuff
bits of the 34 + 8n bits that are subject to stuffing.
"""

from __future__ import annotations

from dataclasses import dataclass

from turbot.protocol import Codec

BITRATE_BPS = 1_000_000
LOAD_LIMIT_PCT = 50.0  # the default rates keep the bus at or under 50 % (headroom for retries)


def worst_case_frame_bits(dlc: int) -> int:
    """Worst-case length on the wire of a standard-id data frame of dlc bytes."""
    if not 0 <= dlc <= 8:
        raise ValueError(f"classic CAN dlc {dlc} outside 0..8")
    return 47 + 8 * dlc + (34 + 8 * dlc - 1) // 4


@dataclass(frozen=True)
class BudgetRow:
    name: str
    frame_id: int
    dlc: int
    cycle_ms: float
    frames_per_cycle: int
    phase: str
    frames_per_s: float
    bits: int
    load_pct: float


def _attr(message, name: str, default):
    attrs = message.dbc.attributes if message.dbc else {}
    return attrs[name].value if name in attrs else default


def budget(
    codec: Codec | None = None, stream_hz: float | None = None, bitrate_bps: int = BITRATE_BPS
) -> list[BudgetRow]:
    """One row per periodic message; ``stream_hz`` overrides the streaming rate."""
    codec = codec or Codec()
    rows = []
    for m in sorted(codec.db.messages, key=lambda m: m.frame_id):
        if not m.cycle_time:
            continue
        phase = str(_attr(m, "TurbotPhase", "always"))
        frames = int(_attr(m, "TurbotFramesPerCycle", 1))
        cycle_ms = float(m.cycle_time)
        if stream_hz is not None and phase == "streaming":
            if stream_hz <= 0:
                raise ValueError("stream rate must be positive")
            cycle_ms = 1000.0 / stream_hz
        rate = frames * 1000.0 / cycle_ms
        bits = worst_case_frame_bits(m.length)
        rows.append(
            BudgetRow(
                m.name,
                m.frame_id,
                m.length,
                cycle_ms,
                frames,
                phase,
                rate,
                bits,
                100.0 * rate * bits / bitrate_bps,
            )
        )
    return rows


def total_pct(rows: list[BudgetRow], phases: set[str] | None = None) -> float:
    """Sum of the loads; ``phases`` restricts to messages of those phases."""
    return sum(r.load_pct for r in rows if phases is None or r.phase in phases)


def scenarios(rows: list[BudgetRow]) -> dict[str, float]:
    """Bus load in each operating phase, and everything at once (the bound)."""
    return {
        "streaming (always + streaming)": total_pct(rows, {"always", "streaming"}),
        "homing (always + homing)": total_pct(rows, {"always", "homing"}),
        "all periodic messages at once": total_pct(rows),
    }


def format_table(rows: list[BudgetRow], bitrate_bps: int = BITRATE_BPS) -> str:
    lines = [
        f"Classic CAN at {bitrate_bps / 1e6:g} Mbit/s, worst-case bit stuffing, 11-bit ids",
        f"{'message':<22} {'id':>5} {'dlc':>3} {'phase':<9} {'frames/s':>9} "
        f"{'bits':>5} {'load %':>7}",
    ]
    for r in rows:
        lines.append(
            f"{r.name:<22} 0x{r.frame_id:03X} {r.dlc:>3} {r.phase:<9} {r.frames_per_s:>9.1f} "
            f"{r.bits:>5} {r.load_pct:>7.2f}"
        )
    for label, pct in scenarios(rows).items():
        lines.append(f"total, {label:<34} {pct:>7.2f} %")
    worst = total_pct(rows)
    verdict = "within" if worst <= LOAD_LIMIT_PCT else "OVER"
    lines.append(f"bound: {worst:.2f} % {verdict} the {LOAD_LIMIT_PCT:g} % budget")
    return "\n".join(lines)
