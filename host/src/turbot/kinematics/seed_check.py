"""Our kinematics against the seed's numbers: ``python -m turbot.kinematics.seed_check``.

Prints ``quantity | ours | seed | note``.  Where we do not reproduce a number the note says
why (an unstated parameter, a typo, another reading); nothing is tuned to match.  Grids and
scenarios (all fixed here, run time ~20-40 s):

* Table 4.1 from Eq. 4.1: theta in [0, pi] (bending up to 90 deg either way in the plane
  delta) with 1 deg steps and delta in 1 deg steps; for segment 3, theta2, theta3 at the
  extremes {0, pi} (the map is linear in theta) and delta2, delta3 on a 5 deg grid.
  "+-90 deg in 1 s" is read as sweeping the segment from -90 to +90 deg in one second
  (|theta_dot| = pi rad/s).
* Eq. 4.7: joint space = the 9 absolute backbone displacements of Eq. 4.1 (segment 3's
  actuators carry segment 2's motion), ``J_q psi`` the 9x6 block of
  :func:`~turbot.kinematics.joint_jacobian`, ``J_xc psi`` the position rows of Eq. 5.6
  without q_ins, the Eq. 4.4 pseudo-inverse with eps = 1e-7 (mm units).  Grid Q: theta_i
  in [0, 90 deg] (Fig. 4.9's axes) in 7.5 deg steps, delta1 in {0, 30, 60} deg,
  delta2, delta3 in {0, 60} deg (13^3 x 12 = 26364 configurations).
* Chapter 7 (robot 26/20/19 mm, Table 7.1, no sheath, W1 = I, the lens model of
  :class:`~turbot.control.occlusion.Endoscope`): pose keeping from a C-shaped posture
  (every segment bent 15 deg toward the view axis, delta = pi, q_ins = 0) for 2 s; circle
  of radius 10 mm in the plane normal to the view axis, centre on the axis 50 mm from the
  lens (chosen: mid-reach of the 65 mm robot), start on the circle's point nearest the
  robot side, end-effector z along the axis, one turn in 8 s (chosen), starting from the
  minimum-norm solution reached from the C posture.
"""

from __future__ import annotations

import itertools
import math
import time
from dataclasses import dataclass

import numpy as np

from ..control.occlusion import (
    Endoscope,
    OcclusionParams,
    endoscope_center_distance,
    simulate_algorithm5,
    visual_occlusion_index,
)
from . import _core
from .forward import forward
from .geometry import HALF_PI, RobotGeometry
from .jacobian import jacobian
from .joint_map import joint_jacobian, joint_positions
from .pinv import regularized_pinv


@dataclass
class Row:
    quantity: str
    ours: str
    seed: str
    note: str


# ---------------------------------------------------------------- Table 4.1 (Eq. 4.1)
def table_4_1_rows(geometry: RobotGeometry | None = None) -> list[Row]:
    """Joint strokes and speeds from Eq. 4.1 (Table 4.1)."""
    g = geometry or RobotGeometry()
    thetas = np.radians(np.arange(0.0, 181.0, 1.0))
    deltas = np.radians(np.arange(0.0, 360.0, 1.0))
    # Segments 1 and 2: the map of one segment is the same; sweep it through joint_positions.
    q1 = [
        joint_positions([t, d, HALF_PI, 0, HALF_PI, 0, 0], geometry=g)[0]
        for t in thetas
        for d in deltas
    ]
    stroke1 = max(q1) - min(q1)
    # Segment 3 carries segment 2's motion.  The map is linear in theta, so the extremes
    # are at theta2, theta3 in {0, pi}; the deltas are searched on a 5 deg grid.
    ends = (0.0, math.pi)
    d_c = np.radians(np.arange(0.0, 360.0, 5.0))
    q3 = [
        joint_positions([HALF_PI, 0, t2, d2, t3, d3, 0], geometry=g)[6]
        for t2, t3 in itertools.product(ends, ends)
        for d2, d3 in itertools.product(d_c, d_c)
    ]
    stroke3 = max(q3) - min(q3)
    # Same at the bending plane midway between two backbones (delta = 30 deg).
    mid = math.radians(30.0)
    qm = [joint_positions([t, mid, HALF_PI, 0, HALF_PI, 0, 0], geometry=g)[:3] for t in thetas]
    stroke_mid = float(np.ptp(np.array(qm), axis=0).max())
    # Speeds: |theta_dot| = pi rad/s (-90 -> +90 deg in 1 s) through the joint Jacobian.
    rate = math.pi
    sp1 = (
        max(
            float(
                np.abs(joint_jacobian([t, d, HALF_PI, 0, HALF_PI, 0, 0], geometry=g)[:3, 0]).max()
            )
            for t in thetas[::10]
            for d in deltas[::5]
        )
        * rate
    )
    jm = joint_jacobian([HALF_PI, mid, HALF_PI, mid, HALF_PI, mid, 0], geometry=g)
    sp_mid = float(np.abs(jm[:3, 0]).max()) * rate
    sp3 = (
        float(
            np.abs(joint_jacobian([HALF_PI, 0] * 3 + [0], geometry=g)[6:9, 2:5:2].sum(axis=1)).max()
        )
        * rate
    )
    sp3_mid = float(np.abs(jm[6:9, 2:5:2].sum(axis=1)).max()) * rate
    why = (
        "seed value = pi r cos30 = stroke when the bending plane is midway between two "
        "backbones (delta = 30+k60 deg), where the most-loaded backbone gets cos30 of the "
        "lever; a plane through a backbone (delta_ij = 0) needs pi r. Seed states no delta "
        "(equivalently its numbers fit r = 1.49 mm)"
    )
    return [
        Row("Tab 4.1 seg1/seg2 joint stroke, worst delta [mm]", f"{stroke1:.3f}", "4.7", why),
        Row(
            "Tab 4.1 seg1/seg2 joint stroke, delta=30deg [mm]",
            f"{stroke_mid:.3f}",
            "4.7",
            "reproduced with the delta = 30 deg reading",
        ),
        Row(
            "Tab 4.1 seg3 joint stroke, worst deltas [mm]",
            f"{stroke3:.3f}",
            "9.4",
            "2 pi r: segment 3's actuators add segment 2's stroke (Eq. 4.1); same cos30 cause",
        ),
        Row(
            "Tab 4.1 seg3 joint stroke, delta=30deg [mm]",
            f"{2 * stroke_mid:.3f}",
            "9.4",
            "reproduced (both segments bent in the same plane)",
        ),
        Row(
            "Tab 4.1 seg1/seg2 max joint speed, worst delta [mm/s]",
            f"{sp1:.3f}",
            "4.7",
            "|theta_dot| = pi rad/s (-90 -> +90 deg in 1 s); 90 deg/s would give half",
        ),
        Row(
            "Tab 4.1 seg1/seg2 max joint speed, delta=30deg [mm/s]",
            f"{sp_mid:.3f}",
            "4.7",
            "reproduced with the delta = 30 deg reading",
        ),
        Row(
            "Tab 4.1 seg3 max joint speed, worst delta [mm/s]",
            f"{sp3:.3f}",
            "9.4",
            "segments 2 and 3 bending together in one plane",
        ),
        Row(
            "Tab 4.1 seg3 max joint speed, delta=30deg [mm/s]",
            f"{sp3_mid:.3f}",
            "9.4",
            "reproduced with the delta = 30 deg reading",
        ),
    ]


# ---------------------------------------------------------------- Eq. 4.7
def max_sigma_xq(geometry: RobotGeometry, eps: float = 1e-7, unit_mm: float = 1.0) -> float:
    """Max over the grid Q of the top singular value of J_xc q = J_xc psi J_q psi^+ (Eq. 4.5)."""
    thetas = np.radians(np.arange(0.0, 90.1, 7.5))
    d1s = np.radians([0.0, 30.0, 60.0])
    d23 = np.radians([0.0, 60.0])
    best = 0.0
    for t1, t2, t3 in itertools.product(thetas, thetas, thetas):
        for d1, d2, d3 in itertools.product(d1s, d23, d23):
            psi = [t1, d1, t2, d2, t3, d3, 0.0]
            jx = jacobian(psi, geometry=geometry)[:3, :6] / unit_mm
            jq = joint_jacobian(psi, geometry=geometry)[:9, :6] / unit_mm
            jxq = jx @ regularized_pinv(jq, eps)
            best = max(best, float(np.linalg.svd(jxq, compute_uv=False)[0]))
    return best


def eq_4_7_rows() -> list[Row]:
    """Joint-level accuracy of Eq. 4.7 for 0.1 mm."""
    dx = 0.1
    ours = RobotGeometry()
    ch7 = RobotGeometry(lengths_mm=(26.0, 20.0, 19.0))
    s_ours = max_sigma_xq(ours)
    s_ours_m = max_sigma_xq(ours, unit_mm=1000.0)  # same eps with J in metres
    s_ch7 = max_sigma_xq(ch7)
    root9 = 3.0
    return [
        Row(
            "Eq 4.7 max sigma(J_xc q), 18/20/15 mm",
            f"{s_ours:.2f}",
            "76.9 (=0.1/0.0013)",
            f"max at the straight robot; eps=1e-7 in metres instead of mm: {s_ours_m:.2f}",
        ),
        Row(
            "Eq 4.7 |dq|min (2-norm, 9 joints), 18/20/15 [mm]",
            f"{dx / s_ours:.4f}",
            "0.0013",
            "not reproduced with the 18/20/15 mm robot and Eq. 4.7 read literally",
        ),
        Row(
            "  same per joint (2-norm/sqrt 9), 18/20/15 [mm]",
            f"{dx / s_ours / root9:.4f}",
            "0.0013",
            "per-joint reading: every joint error <= e  =>  |dq| <= 3e",
        ),
        Row(
            "  2-norm, 26/20/19 mm (ch. 7 robot) [mm]",
            f"{dx / s_ch7:.4f}",
            "0.0037 (Fig 4.9 e_i)",
            "= the seed's Fig. 4.9 minimum for 0.1 e_i: the seed's grid used this robot",
        ),
        Row(
            "  per joint, 26/20/19 mm [mm]",
            f"{dx / s_ch7 / root9:.5f}",
            "0.0013",
            "reproduced (0.00125 -> 0.0013) with both the 26/20/19 robot and the per-joint "
            "reading, neither stated in 4.4.2.1",
        ),
    ]


# ---------------------------------------------------------------- Eq. 5.8 evidence
def _fd_jacobian(psi: np.ndarray, h: float = 1e-6) -> np.ndarray:
    J = np.zeros((6, 7))
    _p, R = forward(psi)
    for k in range(7):
        a = psi.copy()
        b = psi.copy()
        a[k] += h
        b[k] -= h
        pa, Ra = forward(a)
        pb, Rb = forward(b)
        J[:3, k] = (pa - pb) / (2 * h)
        W = (Ra - Rb) / (2 * h) @ R.T
        J[3:, k] = (W[2, 1], W[0, 2], W[1, 0])
    return J


def printed_eq58_jacobian(psi: np.ndarray, lengths=(18.0, 20.0, 15.0)) -> np.ndarray:
    """Eq. 5.6 assembled with the adjoint of Eq. 5.8 exactly as printed (for evidence)."""
    points, rotations, local = _core.chain(list(map(float, psi)), lengths)
    tip = np.array(points[3])
    J = np.zeros((6, 7))
    for i in range(3):
        R = np.array(rotations[i]).reshape(3, 3)
        o = np.array(points[i + 1]) - tip
        o_hat = np.array([[0, -o[2], o[1]], [o[2], 0, -o[0]], [-o[1], o[0], 0]])
        S = np.block([[R, o_hat], [np.zeros((3, 3)), R]])
        J[:, 2 * i : 2 * i + 2] = S @ np.array(local[i]).T
    J[2, 6] = 1.0
    return J


def jacobian_rows() -> list[Row]:
    rng = np.random.default_rng(2018)
    err_ours = err_printed = 0.0
    for _ in range(100):
        psi = np.r_[
            np.c_[rng.uniform(0, math.pi, 3), rng.uniform(-math.pi, math.pi, 3)].ravel(),
            rng.uniform(-10, 10),
        ]
        fd = _fd_jacobian(psi)
        err_ours = max(err_ours, float(np.abs(jacobian(psi) - fd).max()))
        err_printed = max(err_printed, float(np.abs(printed_eq58_jacobian(psi) - fd).max()))
    return [
        Row(
            "Eq 5.6-5.8 Jacobian vs finite differences, max err",
            f"{err_ours:.1e}",
            "-",
            "100 random configurations; adjoint upper-right block (g_i - g_3)^ R_{i-1}",
        ),
        Row(
            "  with Eq 5.8 as printed ((g_i - g_3)^ alone)",
            f"{err_printed:.1f}",
            "-",
            "printed adjoint misses R_{i-1}: wrong whenever a proximal segment is bent",
        ),
    ]


# ---------------------------------------------------------------- chapter 7
CH7_GEOMETRY = RobotGeometry(lengths_mm=(26.0, 20.0, 19.0))


def c_posture(bend_deg: float = 15.0) -> np.ndarray:
    """Every segment bent ``bend_deg`` toward the view axis (delta = pi), q_ins = 0."""
    return np.array([HALF_PI - math.radians(bend_deg), math.pi] * 3 + [0.0])


def pose_keeping(endoscope: Endoscope, params: OcclusionParams, t_f_s: float = 2.0):
    psi0 = c_posture()
    p0, R0 = forward(psi0, geometry=CH7_GEOMETRY)
    res = simulate_algorithm5(
        psi0, lambda t: (p0, R0), t_f_s, geometry=CH7_GEOMETRY, endoscope=endoscope,
        params=params, rotate_endoscope=False, voi_every=50,
    )  # fmt: skip
    return res


def circle_scenario(endoscope: Endoscope, distance_mm: float = 50.0, radius_mm: float = 10.0):
    """Target function and start pose of the circle-tracking task (module docstring)."""
    lens, axis = endoscope.axis_world(0.0)
    a = np.cross([0.0, 1.0, 0.0], axis)  # in the tilt plane, toward the robot side
    a /= np.linalg.norm(a)
    b = np.cross(axis, a)
    centre = lens + distance_mm * axis
    R_des = np.c_[a, b, axis]

    def target_at(period_s: float):
        def target(t: float):
            ph = 2.0 * math.pi * t / period_s
            return centre + radius_mm * (math.cos(ph) * a + math.sin(ph) * b), R_des

        return target

    return target_at, centre + radius_mm * a, R_des


def circle_runs(
    distance_mm: float = 50.0, period_s: float = 8.0, projector_eps: float | None = 1e-12
):
    endo = Endoscope()
    prm = OcclusionParams(projector_eps=projector_eps)
    target_at, p_start, R_des = circle_scenario(endo, distance_mm)
    # Start: minimum-norm solution reached from the C posture (2 s is ample).
    reach = simulate_algorithm5(
        c_posture(), lambda t: (p_start, R_des), 2.0, geometry=CH7_GEOMETRY, endoscope=endo,
        params=prm, minimal_occlusion=False, rotate_endoscope=False, voi_every=10**9,
    )  # fmt: skip
    psi0 = reach.psi[-1]
    runs = {}
    for mode in ("min-norm", "min-potential"):
        runs[mode] = simulate_algorithm5(
            psi0, target_at(period_s), period_s, geometry=CH7_GEOMETRY, endoscope=endo,
            params=prm, minimal_occlusion=(mode == "min-potential"), voi_every=20,
        )  # fmt: skip
    return runs


def _centreline_voi(res, index: int | None = None) -> float:
    """VOI with r_disk = 0 (backbone centreline), averaged like ``res.voi`` or at one step."""
    prm = OcclusionParams(r_disk_mm=0.0)
    endo = Endoscope()
    ks = range(0, len(res.psi), 20) if index is None else [index]
    vals = [
        visual_occlusion_index(
            res.psi[k], res.gamma_rad[k], geometry=CH7_GEOMETRY, endoscope=endo, params=prm
        )
        for k in ks
    ]
    return float(np.mean(vals))


def _optimal_roll_range(res, every: int = 100) -> tuple[float, float]:
    """Range (deg) of the roll minimising d_c (Eq. 7.17) along a run's tip path."""
    endo = Endoscope()
    gammas = np.radians(np.linspace(-45.0, 45.0, 361))
    best = []
    for k in range(0, len(res.psi), every):
        p = forward(res.psi[k], geometry=CH7_GEOMETRY)[0]
        dc = [endoscope_center_distance(p, g, endo) for g in gammas]
        best.append(math.degrees(gammas[int(np.argmin(dc))]))
    return min(best), max(best)


def ch7_rows() -> list[Row]:
    endo = Endoscope()
    rows: list[Row] = []
    pk = pose_keeping(endo, OcclusionParams())
    v0, v1 = float(pk.voi[0]), float(pk.voi[-1])
    settle = float(pk.voi_t_s[np.argmax(np.abs(pk.voi - v1) <= 0.005)])  # within 0.005
    rows += [
        Row(
            "Ch7 pose keeping: initial VOI",
            f"{v0:.3f}",
            "0.25",
            "initial posture not stated by the seed; ours is the C posture (docstring)",
        ),
        Row(
            "Ch7 pose keeping: final VOI",
            f"{v1:.3f}",
            "0.16",
            f"Table 7.1 values; stiffness assumed; theta2 ends at {pk.psi[-1, 2]:.2f} rad "
            "(beyond the +-90 deg of Tab 4.1: ch. 7 sets no limits, nor do we here)",
        ),
        Row(
            "Ch7 pose keeping: settling time [s]",
            f"{settle:.2f}",
            "~0.8",
            f"tip held within {pk.position_error_mm.max():.3f} mm",
        ),
    ]
    eps_runs = circle_runs(projector_eps=None)
    exact = circle_runs(projector_eps=1e-12)
    near = circle_runs(distance_mm=45.0, projector_eps=1e-12)
    mn, mp = exact["min-norm"], exact["min-potential"]
    opt_lo, opt_hi = _optimal_roll_range(mp)
    rows += [
        Row(
            "Ch7 circle: mean VOI min-norm",
            f"{mn.voi.mean():.3f}",
            "0.29",
            "scenario (depth, normal, speed, start posture) not stated; ours in docstring; "
            "our VOI counts the 2.5 mm body surface (d < r_disk), a stricter reading",
        ),
        Row(
            "Ch7 circle: mean VOI min-potential",
            f"{mp.voi.mean():.3f}",
            "0.11",
            "exact null-space projector (projector_eps=1e-12)",
        ),
        Row(
            "  min-potential, Eq 7.14 as printed",
            f"{eps_runs['min-potential'].voi.mean():.3f}",
            "0.11",
            f"regularised projector leaks grad Pi into the task: tracking error up to "
            f"{eps_runs['min-potential'].position_error_mm.max():.1f} mm (exact: "
            f"{mp.position_error_mm.max():.2f} mm)",
        ),
        Row(
            "  min-norm / min-potential at 45 mm depth",
            f"{near['min-norm'].voi.mean():.3f} / {near['min-potential'].voi.mean():.3f}",
            "0.29 / 0.11",
            "sensitivity to the unstated circle depth",
        ),
        Row(
            "  VOI read on the centreline (d < 0), norm / pot",
            f"{_centreline_voi(mn):.3f} / {_centreline_voi(mp):.3f}",
            "0.29 / 0.11",
            "same runs; Eq. 7.19 gives the formula, not which body points occlude",
        ),
        Row(
            "  pose keeping on the centreline, initial / final",
            f"{_centreline_voi(pk, 0):.3f} / {_centreline_voi(pk, -1):.3f}",
            "0.25 / 0.16",
            "same run as above",
        ),
        Row(
            "Ch7 circle: endoscope roll min / max [deg]",
            f"{math.degrees(mp.gamma_rad.min()):.1f} / {math.degrees(mp.gamma_rad.max()):.1f}",
            "-23.7 / 25.1",
            "roll extremes ~ atan(R / horizontal lens-centre distance): 50 mm depth gives "
            f"~22 deg, 45 mm gives {math.degrees(near['min-potential'].gamma_rad.min()):.1f} / "
            f"{math.degrees(near['min-potential'].gamma_rad.max()):.1f}",
        ),
        Row(
            "  d_c-optimal roll along our circle, min / max [deg]",
            f"{opt_lo:.1f} / {opt_hi:.1f}",
            "-23.7 / 25.1",
            "argmin over gamma of Eq. 7.17 at each tip position (no dynamics)",
        ),
        Row(
            "Ch7 circle: endoscope roll at the end [deg]",
            f"{math.degrees(mp.gamma_rad[-1]):.1f}",
            "~0",
            "Eq. 7.16 with eta2 = 30 (SI) lags the optimal roll by ~0.5-0.8 s, so after one "
            "8 s turn it has not returned; the seed's turn was probably slower (not stated)",
        ),
    ]
    return rows


def all_rows() -> list[Row]:
    return table_4_1_rows() + eq_4_7_rows() + jacobian_rows() + ch7_rows()


def format_table(rows: list[Row]) -> str:
    w0 = max(len(r.quantity) for r in rows)
    w1 = max(len(r.ours) for r in rows)
    w2 = max(len(r.seed) for r in rows)
    head = f"{'quantity':<{w0}} | {'ours':>{w1}} | {'seed':>{w2}} | note"
    lines = [head, "-" * len(head)]
    lines += [f"{r.quantity:<{w0}} | {r.ours:>{w1}} | {r.seed:>{w2}} | {r.note}" for r in rows]
    return "\n".join(lines)


def main() -> None:
    t0 = time.perf_counter()
    print(format_table(all_rows()))
    print(f"\n(run time {time.perf_counter() - t0:.1f} s)")


if __name__ == "__main__":
    main()
