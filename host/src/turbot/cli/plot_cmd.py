"""`turbot plot FILE`: PNG plots from a recording.

Joint positions, commanded and measured configuration, faults on the time
axis, and the bus load (each frame's exact stuffed length, per 100 ms).
"""

from __future__ import annotations

import argparse
import math
from collections import defaultdict
from pathlib import Path

from turbot.cli.record_cmd import decode_log, read_log
from turbot.exitcodes import ExitCode, UserError
from turbot.profile import JOINT_NAMES


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("plot", help="PNG plots from a recording")
    p.add_argument("file", help="a python-can log (.log, .asc, .blf, ...)")
    p.add_argument("--out", help="PNG path (default: FILE with .png)")
    p.set_defaults(handler=run)


def _frame_bits():
    from sim_can.bitstream import frame_bits

    return frame_bits


def plot_recording(path: str, out: str) -> str:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        raise UserError(
            "plotting needs matplotlib: pip install 'turbot[plot]'", ExitCode.FAILED
        ) from None
    messages = read_log(path)
    if not messages:
        raise UserError(f"{path} holds no frames", ExitCode.FILE_ERROR)
    joints: dict[int, list[tuple[float, float]]] = defaultdict(list)
    meas: dict[int, list[tuple[float, float]]] = defaultdict(list)
    cmd: dict[int, list[tuple[float, float]]] = defaultdict(list)
    faults: list[tuple[float, str]] = []
    for t, name, _node, s in decode_log(messages):
        if name == "JOINT_STATUS":
            joints[int(s["joint_index"])].append((t, s["position_mm"]))
        elif name == "CONFIG_STATUS":
            meas[int(s["segment"])].append((t, math.degrees(s["theta_rad"])))
        elif name.startswith("CONFIG_SETPOINT_SEG"):
            cmd[int(name[-1])].append((t, math.degrees(s["theta_rad"])))
        elif name == "FAULT_REPORT" and s["active"]:
            faults.append((t, str(int(s["code"]))))
    frame_bits = _frame_bits()
    t0 = messages[0].timestamp
    bins: dict[int, int] = defaultdict(int)
    for m in messages:
        if not m.is_error_frame:
            bins[int((m.timestamp - t0) / 0.1)] += frame_bits(m.arbitration_id, bytes(m.data))
    fig, ax = plt.subplots(4, 1, figsize=(11, 12), sharex=True)
    for j, series in sorted(joints.items()):
        if j < 9 and series:
            ts, ys = zip(*series, strict=True)
            ax[0].plot(ts, ys, label=JOINT_NAMES[j], lw=0.8)
    ax[0].set_ylabel("backbone joint mm")
    ax[0].legend(ncol=5, fontsize=7)
    if joints.get(9):
        ts, ys = zip(*joints[9], strict=True)
        ax[1].plot(ts, ys, color="k", lw=0.8, label="q_ins")
    ax[1].set_ylabel("insertion mm")
    for seg in (1, 2, 3):
        if cmd.get(seg):
            ts, ys = zip(*cmd[seg], strict=True)
            ax[2].plot(ts, ys, "--", lw=0.8, label=f"theta{seg} commanded")
        if meas.get(seg):
            ts, ys = zip(*meas[seg], strict=True)
            ax[2].plot(ts, ys, lw=0.8, label=f"theta{seg} measured")
    ax[2].set_ylabel("bending angle deg")
    ax[2].legend(ncol=3, fontsize=7)
    xs = sorted(bins)
    ax[3].step([x * 0.1 for x in xs], [bins[x] / 0.1 / 1e6 * 100 for x in xs], where="post")
    ax[3].axhline(50, color="r", ls=":", lw=0.8)
    ax[3].set_ylabel("bus load % (1 Mbit/s)")
    ax[3].set_xlabel("time s")
    for a in ax:
        for t, _code in faults:
            a.axvline(t, color="r", lw=0.8)
    for t, code in faults:
        ax[0].annotate(f"fault {code}", (t, ax[0].get_ylim()[1]), fontsize=7, color="r")
    fig.suptitle(Path(path).name)
    fig.tight_layout()
    fig.savefig(out, dpi=90)
    plt.close(fig)
    return out


def run(args: argparse.Namespace) -> int:
    out = args.out or str(Path(args.file).with_suffix(".png"))
    print(f"wrote {plot_recording(args.file, out)}")
    return int(ExitCode.OK)
