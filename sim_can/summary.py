"""Human-readable bus statistics (printed by the server on exit and by `ctl stats`)."""

from __future__ import annotations


def format_summary(snap: dict) -> str:
    lat = snap["lateness_us"]
    lines = [
        f"bus {snap['bus']} @ {snap['bitrate'] // 1000} kbit/s: "
        f"{snap['elapsed_s']:.3f} s, load {100 * snap['load']:.2f} % "
        f"(busy {snap['busy_s']:.4f} s), {snap['frames']} frames "
        f"({snap['frames_per_s']:.1f}/s), {snap['stuff_bits']} stuff bits",
        f"  errors: {snap['error_frames']} error frames, {snap['corrupted']} corrupted, "
        f"{snap['dropped']} dropped; delivery lateness p50 {lat['p50']} us, "
        f"p99 {lat['p99']} us, max {lat['max']} us",
    ]
    if "server_cpu_s" in snap and snap["elapsed_s"] > 0:
        cpu = snap["server_cpu_s"]
        lines.append(
            f"  server CPU {cpu:.3f} s ({100 * cpu / snap['elapsed_s']:.1f} % of one core)"
        )
    if snap["per_id"]:
        lines.append("  id           frames    frames/s   load %")
        for key, row in snap["per_id"].items():
            lines.append(
                f"  {key:<10} {row['frames']:>8} {row['frames_per_s']:>11.1f} "
                f"{100 * row['load']:>8.3f}"
            )
    for n in snap["nodes"]:
        lines.append(
            f"  node #{n['nid']} {n['name']}: {n['state']} tec {n['tec']}, "
            f"tx {n['tx_frames']} rx {n['rx_frames']}, tx dropped {n['tx_dropped']}, "
            f"rx overflow {n['rx_overflow']}"
        )
    return "\n".join(lines)
