"""Scalar fast path of the MBCR kinematics (Eq. 5.1-5.8), shared by the public API.

Why a scalar path: the control step works on 3-vectors, 3x3 rotations and a 6x7 Jacobian.
At that size numpy's per-call overhead (~1 us per ufunc/matmul, more for array creation)
dominates the arithmetic, so the chain is evaluated with ``math`` on Python floats, with
closed-form rotations (Rodrigues form of Eq. 5.2) and the trigonometry of each segment
computed once and reused by the pose and by the Jacobian.  Results are turned into numpy
arrays once, at the API boundary.

Internal representation: points are 3-tuples, rotations are row-major 9-tuples, Jacobian
columns are 6-tuples ``(vx, vy, vz, wx, wy, wz)``.

Straight limit: with ``phi = pi/2 - theta`` (bend angle measured from straight) Eq. 5.1 is
``g = l [c_d A, -s_d A, B]`` with ``A = (1 - cos phi)/phi`` and ``B = sin phi / phi``; the
Jacobian entries of Eq. 5.7 are ``chi3 = A``, ``chi1 = dA/dtheta = -A'(phi)`` and
``chi2 = dB/dtheta = -B'(phi)``.  For ``|phi| < SERIES_PHI`` the four functions are
evaluated by their Taylor series (truncation error < 1e-17 there), so ``theta = pi/2`` is
never a division by zero and there is no cancellation near it.
"""

from __future__ import annotations

import math

HALF_PI = 0.5 * math.pi
SERIES_PHI = 0.05  # rad; below this the Taylor series of A, B, A', B' are used

Vec3 = tuple[float, float, float]
Rot9 = tuple[float, float, float, float, float, float, float, float, float]
Col6 = tuple[float, float, float, float, float, float]

IDENTITY9: Rot9 = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)


def shape_functions(phi: float) -> tuple[float, float, float, float]:
    """Return ``(A, B, dA/dphi, dB/dphi)`` with ``A=(1-cos phi)/phi``, ``B=sin(phi)/phi``."""
    if abs(phi) < SERIES_PHI:
        p2 = phi * phi
        # Horner forms of the Taylor series (next omitted terms are O(phi^10) / 4e8).
        a = phi * (0.5 - p2 * (1 / 24 - p2 * (1 / 720 - p2 * (1 / 40320 - p2 / 3628800))))
        b = 1.0 - p2 * (1 / 6 - p2 * (1 / 120 - p2 * (1 / 5040 - p2 / 362880)))
        da = 0.5 - p2 * (1 / 8 - p2 * (1 / 144 - p2 * (1 / 5760 - p2 / 403200)))
        db = -phi * (1 / 3 - p2 * (1 / 30 - p2 * (1 / 840 - p2 / 45360)))
        return a, b, da, db
    s = math.sin(phi)
    c = math.cos(phi)
    h = math.sin(0.5 * phi)
    v = 2.0 * h * h  # 1 - cos(phi) without cancellation
    a = v / phi
    b = s / phi
    da = (phi * s - v) / (phi * phi)
    db = (phi * c - s) / (phi * phi)
    return a, b, da, db


def segment_local(theta: float, delta: float, length: float) -> tuple[Vec3, Rot9, Col6, Col6]:
    """Pose and Jacobian of one segment in the frame of its base disk.

    Returns ``(g, R, j_theta, j_delta)``: the end-disk position (Eq. 5.1), its rotation
    (Eq. 5.2, closed form) and the two columns of the segment Jacobian (Eq. 5.7, with
    ``l_j`` read as ``l_i``) giving the twist of the end disk's origin in the base frame.
    """
    phi = HALF_PI - theta
    sd = math.sin(delta)
    cd = math.cos(delta)
    a, b, da, db = shape_functions(phi)
    sp = math.sin(phi)  # = cos(theta)
    h = math.sin(0.5 * phi)
    vp = 2.0 * h * h  # = 1 - sin(theta)
    cp = 1.0 - vp  # = sin(theta)
    la = length * a
    g = (cd * la, -sd * la, length * b)
    # Eq. 5.2: R = Rz(-delta) Ry(phi) Rz(delta) = rotation by phi about n = (s_d, c_d, 0).
    vsc = vp * sd * cd
    rot = (
        cp + vp * sd * sd,
        vsc,
        sp * cd,
        vsc,
        cp + vp * cd * cd,
        -sp * sd,
        -sp * cd,
        sp * sd,
        cp,
    )
    # Eq. 5.7, column theta: chi1 = -A'(phi), chi2 = -B'(phi).
    l_chi1 = -length * da
    j_theta = (cd * l_chi1, -sd * l_chi1, -length * db, -sd, -cd, 0.0)
    # Eq. 5.7, column delta: chi3 = A; (c_theta, -1 + s_theta) = (sin phi, -(1 - cos phi)).
    j_delta = (-sd * la, -cd * la, 0.0, cd * sp, -sd * sp, -vp)
    return g, rot, j_theta, j_delta


def partial_segment_local(
    theta: float, delta: float, length: float, frac: float
) -> tuple[Vec3, Col6, Col6]:
    """Point at arc fraction ``frac`` of a segment: position and d/d(theta, delta) columns.

    Constant curvature: the point is the end disk of a segment of length ``frac*l`` bent
    by ``frac*phi``, so ``theta_s = pi/2 + frac (theta - pi/2)`` and ``d theta_s/d theta =
    frac`` (chain rule on Eq. 5.7).
    """
    theta_s = HALF_PI + frac * (theta - HALF_PI)
    g, _rot, jt, jd = segment_local(theta_s, delta, frac * length)
    jt = (frac * jt[0], frac * jt[1], frac * jt[2], frac * jt[3], frac * jt[4], frac * jt[5])
    return g, jt, jd


def mat_mul(a: Rot9, b: Rot9) -> Rot9:
    """Row-major 3x3 product ``a @ b``."""
    a0, a1, a2, a3, a4, a5, a6, a7, a8 = a
    b0, b1, b2, b3, b4, b5, b6, b7, b8 = b
    return (
        a0 * b0 + a1 * b3 + a2 * b6,
        a0 * b1 + a1 * b4 + a2 * b7,
        a0 * b2 + a1 * b5 + a2 * b8,
        a3 * b0 + a4 * b3 + a5 * b6,
        a3 * b1 + a4 * b4 + a5 * b7,
        a3 * b2 + a4 * b5 + a5 * b8,
        a6 * b0 + a7 * b3 + a8 * b6,
        a6 * b1 + a7 * b4 + a8 * b7,
        a6 * b2 + a7 * b5 + a8 * b8,
    )


def mat_vec(a: Rot9, x: float, y: float, z: float) -> Vec3:
    """Row-major 3x3 times vector."""
    return (
        a[0] * x + a[1] * y + a[2] * z,
        a[3] * x + a[4] * y + a[5] * z,
        a[6] * x + a[7] * y + a[8] * z,
    )


Chain = tuple[list[Vec3], list[Rot9], list[tuple[Col6, Col6]]]


def chain(psi: list[float], lengths: tuple[float, float, float]) -> Chain:
    """Evaluate Eq. 5.1-5.4 along the robot.

    Returns ``(points, rotations, local_columns)``: ``points[i]`` is the origin of the end
    disk of segment i (``points[0]`` the base disk, at ``(0, 0, q_ins)``: q_ins translates
    along z of {G0}), ``rotations[i]`` its orientation in {G0} (``rotations[0]`` the
    identity base rotation), and ``local_columns[i-1]`` the Eq. 5.7 columns of segment i
    expressed in the frame of its base disk.
    """
    points: list[Vec3] = [(0.0, 0.0, psi[6])]
    rotations: list[Rot9] = [IDENTITY9]
    local: list[tuple[Col6, Col6]] = []
    px, py, pz = 0.0, 0.0, psi[6]
    rot = IDENTITY9
    for i in range(3):
        g, r_loc, jt, jd = segment_local(psi[2 * i], psi[2 * i + 1], lengths[i])
        dx, dy, dz = mat_vec(rot, g[0], g[1], g[2])  # Eq. 5.4
        px += dx
        py += dy
        pz += dz
        rot = mat_mul(rot, r_loc)  # Eq. 5.3 (moving-frame product)
        points.append((px, py, pz))
        rotations.append(rot)
        local.append((jt, jd))
    return points, rotations, local


def world_column(rot: Rot9, col: Col6, ox: float, oy: float, oz: float) -> Col6:
    """Map a segment-frame twist column to {G0} at a reference point (corrected Eq. 5.8).

    ``omega = R w``, ``v = R v_loc + (g_i - x_ref) x omega`` where ``(ox, oy, oz) = g_i -
    x_ref``: the adjoint ``[[R, (g_i - x_ref)^ R], [0, R]]``.  The seed prints the upper
    right block as ``(g_i - g_3)^`` without ``R``; see the package docstring.
    """
    vx, vy, vz = mat_vec(rot, col[0], col[1], col[2])
    wx, wy, wz = mat_vec(rot, col[3], col[4], col[5])
    return (
        vx + oy * wz - oz * wy,
        vy + oz * wx - ox * wz,
        vz + ox * wy - oy * wx,
        wx,
        wy,
        wz,
    )


def jacobian_columns(ch: Chain) -> list[Col6]:
    """Seven columns of Eq. 5.6 for the end disk of segment 3."""
    points, rotations, local = ch
    tx, ty, tz = points[3]
    cols: list[Col6] = []
    for i in range(3):
        gx, gy, gz = points[i + 1]
        rot = rotations[i]  # {G0} <- base frame of segment i+1
        jt, jd = local[i]
        ox, oy, oz = gx - tx, gy - ty, gz - tz
        cols.append(world_column(rot, jt, ox, oy, oz))
        cols.append(world_column(rot, jd, ox, oy, oz))
    cols.append((0.0, 0.0, 1.0, 0.0, 0.0, 0.0))  # $_ins
    return cols


def point_translational_columns(
    psi: list[float], lengths: tuple[float, float, float], ch: Chain, seg: int, frac: float
) -> tuple[Vec3, list[Vec3]]:
    """Position of a body point and its 3x7 translational Jacobian (Eq. 7.3's J_v^(i)).

    The point lies at arc fraction ``frac`` of segment ``seg`` (0-based).  Segments distal
    to it do not move it (zero columns); q_ins moves it along z.
    """
    points, rotations, local = ch
    rot = rotations[seg]
    bx, by, bz = points[seg]
    g, jt, jd = partial_segment_local(psi[2 * seg], psi[2 * seg + 1], lengths[seg], frac)
    dx, dy, dz = mat_vec(rot, g[0], g[1], g[2])
    px, py, pz = bx + dx, by + dy, bz + dz
    cols: list[Vec3] = []
    zero: Vec3 = (0.0, 0.0, 0.0)
    for i in range(3):
        if i < seg:
            gx, gy, gz = points[i + 1]
            ox, oy, oz = gx - px, gy - py, gz - pz
            for col in local[i]:
                c = world_column(rotations[i], col, ox, oy, oz)
                cols.append((c[0], c[1], c[2]))
        elif i == seg:
            for col in (jt, jd):
                cols.append(mat_vec(rot, col[0], col[1], col[2]))
        else:
            cols.append(zero)
            cols.append(zero)
    cols.append((0.0, 0.0, 1.0))
    return (px, py, pz), cols
