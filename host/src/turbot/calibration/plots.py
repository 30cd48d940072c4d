"""Before/after figures in the manner of the seed's Figs. 5.4 and 5.5 (PNG, Agg)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from turbot.calibration.backlash import SegmentFit, _design, _lost_motion_basis
from turbot.calibration.evaluate import SegmentErrors

SEED_DELTAS_DEG = (-30.0, 0.0, -30.0)  # Fig. 5.4: delta1 = -30, delta2 = 0, delta3 = -30


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def bending_sweep(
    before: Sequence[SegmentErrors], after: Sequence[SegmentErrors], path: str | Path
) -> Path:
    """Measured versus commanded bending angle per segment (Fig. 5.4), before and after."""
    plt = _pyplot()
    fig, axes = plt.subplots(1, len(before), figsize=(4.2 * len(before), 4.0), squeeze=False)
    for ax, b, a in zip(axes[0], before, after, strict=True):
        cmd = b.thetas_deg
        ax.plot([cmd.min(), cmd.max()], [cmd.min(), cmd.max()], "r-", lw=1, label="ideal")
        ax.plot(
            cmd,
            b.measured_deg[:, 0],
            "o-",
            ms=3,
            label=f"before ({b.mean_abs_error_deg():.2f} deg)",
        )
        ax.plot(
            a.thetas_deg,
            a.measured_deg[:, 0],
            "s-",
            ms=3,
            label=f"after ({a.mean_abs_error_deg():.2f} deg)",
        )
        ax.set_title(f"segment {b.segment + 1}, delta {b.deltas_deg[0]:g} deg")
        ax.set_xlabel("commanded theta [deg]")
        ax.set_ylabel("measured theta [deg]")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def error_maps(
    before: Sequence[SegmentErrors], after: Sequence[SegmentErrors] | None, path: str | Path
) -> Path:
    """Bending error over theta x delta per segment (Fig. 5.5): before (top) and
    after (bottom), or one row when there is no after."""
    plt = _pyplot()
    n = len(before)
    rows = [(0, before, "before" if after is not None else "")]
    if after is not None:
        rows.append((1, after, "after"))
    fig, axes = plt.subplots(len(rows), n, figsize=(4.4 * n, 3.6 * len(rows)), squeeze=False)
    for row, results, label in rows:
        for col, r in enumerate(results):
            ax = axes[row][col]
            err = r.error_deg
            lim = max(float(np.max(np.abs(err))), 1e-3)
            im = ax.pcolormesh(
                r.deltas_deg,
                r.thetas_deg,
                err,
                cmap="coolwarm",
                vmin=-lim,
                vmax=lim,
                shading="nearest",
            )
            fig.colorbar(im, ax=ax, label="theta error [deg]")
            ax.set_title(
                f"segment {r.segment + 1} {label}: mean |e| {r.mean_abs_error_deg():.3f} deg"
            )
            ax.set_xlabel("delta [deg]")
            ax.set_ylabel("commanded theta [deg]")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def backlash_fits(fits: Sequence[SegmentFit], path: str | Path) -> Path:
    """Lost motion of each segment's first joint against the nut travel since the
    last reversal, on the strokes along its own bend plane: the data (the fitted
    lost motion plus the fit's residual projected on this joint: the other two
    joints' transitions show through it), the Eq. 8.64 fit and the Eq. 5.10 step."""
    plt = _pyplot()
    fig, axes = plt.subplots(1, len(fits), figsize=(4.4 * len(fits), 3.8), squeeze=False)
    for ax, f in zip(axes[0], fits, strict=True):
        data, x = f.data, f.x
        if data is None or x is None:
            continue
        a = f.joints[0].transition_per_mm
        coef = np.append(x[:6], 1.0)
        smooth = _lost_motion_basis(data, a) @ coef
        step = _lost_motion_basis(data, (np.inf, np.inf)) @ coef
        PA, Pg = _design(data, a)
        residual = Pg - np.einsum("kin,n->ki", PA, x)
        measured = smooth + residual
        d = np.abs(data.s_mm[:, 0] - data.start_mm[data.stroke, 0])
        # The strokes along joint 1's own bend plane (the first four fitted).
        for k in range(min(4, len(data.direction))):
            m = np.nonzero(data.stroke == k)[0]
            fwd = data.direction[k, 0] > 0
            colour = "C0" if fwd else "C1"
            first = k < 2
            ax.plot(
                d[m],
                measured[m, 0] * 1e3,
                "-",
                color=colour,
                lw=3,
                alpha=0.3,
                label=("data, " + ("forward" if fwd else "backward")) if first else None,
            )
            ax.plot(
                d[m],
                smooth[m, 0] * 1e3,
                "--",
                color=colour,
                lw=1.2,
                label="Eq. 8.64 fit" if first else None,
            )
            ax.plot(
                d[m],
                step[m, 0] * 1e3,
                ":",
                color=colour,
                lw=1.0,
                label="Eq. 5.10" if first else None,
            )
        ax.set_title(
            f"segment {f.segment + 1}: fit residual {f.residual_um_rms:.1f} um (8.64), "
            f"{f.residual_sign_um_rms:.1f} um (5.10)",
            fontsize=9,
        )
        ax.set_xlabel("nut travel since the reversal [mm]")
        ax.set_ylabel(f"lost motion of q{f.segment + 1}1 [um]")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)
