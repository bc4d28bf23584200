"""The streaming estimator's per-frame update, compiled with numba.

One call of :func:`estimate_frame` does all the arithmetic of
:meth:`~teleimp_sim.estimation.estimator.StiffnessEstimator.push_markers`: the closed-form
inversion of the arm triangle (:func:`teleimp_sim.estimation.components.solve` on floats, with
its held, rejected and singular rules), the DH chain of Table I, the Jacobian J and the gravity
Hessian d tau_g/dq (:meth:`HumanArmKinematics.terms_of_floats
<teleimp_sim.estimation.kinematics.HumanArmKinematics.terms_of_floats>`), the external-load
term d(J^T f0)/dq (:meth:`HumanArmKinematics.load_torque_derivative
<teleimp_sim.estimation.kinematics.HumanArmKinematics.load_torque_derivative>`), and eq. (5)
with the damped pseudo-inverse and the SPD projection
(:func:`teleimp_sim.estimation._compiled_model.stiffness`). The formulas are those
of the modules named, written out on scalars; ``tests/test_estimation_compiled.py`` holds each
routine equal to them.

The estimator keeps its constants (calibration, kinematics, options) and its state (the held
posture and shoulder position) in one float vector ``st`` whose slots are named by the
constants below, and a workspace ``wk`` (J and G_J, read back only when the model is a variant
that the estimator evaluates in numpy). Compiled functions are cached on disk
(``cache=True``): the first run on a machine compiles them (a few seconds), later runs load
them. They use numpy's error model (a division by zero gives inf or NaN, as in the numpy
reference); the one place where the reference computes on Python floats, whose division by zero
raises, the arm triangle's inversion, tests its divisors explicitly.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numba import types as nt

from teleimp_sim.estimation._compiled_model import PROJECTED as PROJECTED  # a status bit
from teleimp_sim.estimation._compiled_model import SINGULAR, stiffness

# bits of the status that estimate_frame returns (the first four index EstimateFlags);
# SINGULAR (a singular band of the arm triangle, or a damped near-singular J) and PROJECTED
# (K_c projected to SPD) are those of _compiled_model
HELD = 1  # a marker is missing: q and the shoulder position held
REJECTED = 8  # impossible marker geometry: q and the shoulder position held
NEEDS_MODEL = 16  # a model variant: the caller evaluates K_c from wk's J and G_J
MALFORMED = 64  # markers of the wrong shapes: nothing computed, nothing changed

# slots of the estimator's vector ``st``: state first, then constants
S_Q = 0  # (7) the posture of the last accepted frame [rad]
S_SHOULDER = 7  # (3) the shoulder marker of the last accepted frame [m]
S_A_CC = 10  # output: the co-contraction index of the last estimate
C_LENGTHS = 11  # (3) l_u, l_l, l_h [m]
C_CLUSTER = 14  # (15) the hand cluster as components.solve takes it
C_WINDOW = 29  # (7) lower ends of the angles' 2 pi windows [rad]
C_X1 = 36  # sine of the singular-band width
C_LENGTH_TOL = 37  # segment-length tolerance [m]
C_MASS = 38  # (7) link masses [kg]
C_COM = 45  # (7 x 3) link centres of mass in the rotated frames of kinematics._com_in_k [m]
C_DISTAL = 66  # (7) distal masses [kg]
C_GRAVITY = 73  # (3) gravity in {b} [m/s^2]
C_HAS_F0 = 76  # 1 when an external wrench acts on the hand
C_F0 = 77  # (6) that wrench in {b} [N, N m]
C_EVAL_K = 83  # 1: eq. (5) here; 0: a model variant, K_c left to the caller
C_C1 = 84  # c1 of eq. (10)
C_C2 = 85  # c2 of eq. (10)
C_SIG2 = 86  # dls_sigma^2 [m^2/rad^2]
C_LAMBDA2 = 87  # dls_lambda^2 [m^2/rad^2]
C_MIN_EIG = 88  # eigenvalue floor of the SPD projection
C_KBAR = 89  # (7 x 7) Kbar_J row-major [N m/rad]
N_ST = 138

# matrices of the workspace ``wk`` (N_WK x 7 x 7)
W_J = 0  # rows 0..5: J (6 x 7)
W_G = 1  # G_J = d tau_g/dq (+ d(J^T f0)/dq) (7 x 7)
N_WK = 2

_TWO_PI = 2.0 * math.pi


@njit(cache=True, nogil=True, error_model="numpy")
def _max(a: float, b: float) -> float:  # pragma: no cover - compiled
    """Python's ``max(a, b)`` (``a`` unless ``b > a``; NaN handling included)."""
    return b if b > a else a


@njit(cache=True, nogil=True, error_model="numpy")
def _min(a: float, b: float) -> float:  # pragma: no cover - compiled
    """Python's ``min(a, b)`` (``a`` unless ``b < a``)."""
    return b if b < a else a


@njit(cache=True, nogil=True, error_model="numpy")
def _smooth(x: float, half: float) -> float:  # pragma: no cover - compiled
    """The singular-band weight t^2 (3 - 2 t), t = clip((x - half) / half, 0, 1)."""
    t = _min(_max((x - half) / half, 0.0), 1.0)
    return t * t * (3.0 - 2.0 * t)


@njit(cache=True, nogil=True, error_model="numpy")
def invert_arm_triangle(
    sh: np.ndarray,
    el: np.ndarray,
    wr: np.ndarray,
    hand: np.ndarray,
    st: np.ndarray,
    c: np.ndarray,
    s: np.ndarray,
    q: np.ndarray,
) -> int:  # pragma: no cover - compiled
    """Closed-form inverse of the arm triangle, :func:`components.solve` on floats.

    Markers [m] in {b}: ``sh``, ``el``, ``wr`` (3,), ``hand`` (3, 3); the previous posture
    (blended towards in the singular bands), the calibration and the options are read from
    ``st``. Returns HELD (a non-finite marker sum), REJECTED (coincident markers, which raise
    ZeroDivisionError on Python floats; a length or cluster-distance error above the
    tolerance; a non-finite q) or 0 / SINGULAR; on the last two writes q (7,) [rad] (each angle
    in its 2 pi window) and the cos, sin of the angles (7,) as the forward chain takes them
    (``s[5]`` = |(m02, m12)|, the wrist measure).
    """
    total = 0.0  # math.isfinite(sum(map(sum, m))), in the same order
    for v in (sh, el, wr):
        total += v[0] + v[1] + v[2]
    for i in range(3):
        total += hand[i, 0] + hand[i, 1] + hand[i, 2]
    if not math.isfinite(total):
        return HELD
    sx, sy, sz = sh[0], sh[1], sh[2]
    ex, ey, ez = el[0], el[1], el[2]
    wx, wy, wz = wr[0], wr[1], wr[2]
    h0x, h0y, h0z = hand[0, 0], hand[0, 1], hand[0, 2]
    h1x, h1y, h1z = hand[1, 0], hand[1, 1], hand[1, 2]
    h2x, h2y, h2z = hand[2, 0], hand[2, 1], hand[2, 2]
    k = C_CLUSTER
    f00, f01, f02, f10, f11, f12 = st[k], st[k + 1], st[k + 2], st[k + 3], st[k + 4], st[k + 5]
    f20, f21, f22, cx, cy, cz = st[k + 6], st[k + 7], st[k + 8], st[k + 9], st[k + 10], st[k + 11]
    d01, d12, d20 = st[k + 12], st[k + 13], st[k + 14]
    l_u, l_l, l_h = st[C_LENGTHS], st[C_LENGTHS + 1], st[C_LENGTHS + 2]
    # palm frame from the cluster: e1 along h0 - (h1 + h2)/2, e3 along e1 x (h1 - h2)
    ax, ay, az = h0x - 0.5 * (h1x + h2x), h0y - 0.5 * (h1y + h2y), h0z - 0.5 * (h1z + h2z)
    bx, by, bz = h1x - h2x, h1y - h2y, h1z - h2z
    n = math.sqrt(ax * ax + ay * ay + az * az)
    if n == 0.0:
        return REJECTED
    e1x, e1y, e1z = ax / n, ay / n, az / n
    tx, ty, tz = ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx
    n = math.sqrt(tx * tx + ty * ty + tz * tz)
    if n == 0.0:
        return REJECTED
    e3x, e3y, e3z = tx / n, ty / n, tz / n
    e2x, e2y, e2z = e3y * e1z - e3z * e1y, e3z * e1x - e3x * e1z, e3x * e1y - e3y * e1x
    # R7 = [e1 e2 e3] F_loc^T, and p7
    x7x = e1x * f00 + e2x * f10 + e3x * f20
    x7y = e1y * f00 + e2y * f10 + e3y * f20
    x7z = e1z * f00 + e2z * f10 + e3z * f20
    y7x = e1x * f01 + e2x * f11 + e3x * f21
    y7y = e1y * f01 + e2y * f11 + e3y * f21
    y7z = e1z * f01 + e2z * f11 + e3z * f21
    z7x = e1x * f02 + e2x * f12 + e3x * f22
    z7y = e1y * f02 + e2y * f12 + e3y * f22
    z7z = e1z * f02 + e2z * f12 + e3z * f22
    third = 1.0 / 3.0
    p7x = (h0x + h1x + h2x) * third - (x7x * cx + y7x * cy + z7x * cz)
    p7y = (h0y + h1y + h2y) * third - (x7y * cx + y7y * cy + z7y * cz)
    p7z = (h0z + h1z + h2z) * third - (x7z * cx + y7z * cy + z7z * cz)
    # segments and cluster rigidity
    ax, ay, az = ex - sx, ey - sy, ez - sz
    la = math.sqrt(ax * ax + ay * ay + az * az)
    if la == 0.0:
        return REJECTED
    rx, ry, rz = ax / la, ay / la, az / la
    bx, by, bz = wx - ex, wy - ey, wz - ez
    lb = math.sqrt(bx * bx + by * by + bz * bz)
    if lb == 0.0:
        return REJECTED
    ux, uy, uz = bx / lb, by / lb, bz / lb
    tx, ty, tz = p7x - wx, p7y - wy, p7z - wz
    lh = math.sqrt(tx * tx + ty * ty + tz * tz)
    err = _max(abs(la - l_u), abs(lb - l_l))
    err = _max(err, abs(lh - l_h))
    tx, ty, tz = h0x - h1x, h0y - h1y, h0z - h1z
    err = _max(err, abs(math.sqrt(tx * tx + ty * ty + tz * tz) - d01))
    tx, ty, tz = h1x - h2x, h1y - h2y, h1z - h2z
    err = _max(err, abs(math.sqrt(tx * tx + ty * ty + tz * tz) - d12))
    tx, ty, tz = h2x - h0x, h2y - h0y, h2z - h0z
    err = _max(err, abs(math.sqrt(tx * tx + ty * ty + tz * tz) - d20))
    x1 = st[C_X1]
    half = 0.5 * x1
    if half == 0.0:
        return REJECTED
    pi = math.pi
    p0, p2, p4 = st[S_Q], st[S_Q + 2], st[S_Q + 4]
    # shoulder: r = (s2 s1, s2 c1, -c2) in {b}; theta_1 blended towards prev near rho = 0
    rho = math.hypot(rx, ry)
    th2 = math.atan2(rho, -rz)
    th1 = p0 + _smooth(rho, half) * ((math.atan2(rx, ry) - p0 + pi) % _TWO_PI - pi)
    c1, s1, c2, s2 = math.cos(th1), math.sin(th1), math.cos(th2), math.sin(th2)
    x2x, x2y, x2z = -c2 * s1, -c2 * c1, -s2
    y2x, y2y = -c1, s1  # y2z = 0
    z2x, z2y, z2z = s2 * s1, s2 * c1, -c2
    # elbow: l = u x r / |u x r|, alpha = angle(r, u), theta_4 = -alpha
    lx, ly, lz = uy * rz - uz * ry, uz * rx - ux * rz, ux * ry - uy * rx
    sa = math.sqrt(lx * lx + ly * ly + lz * lz)
    th4 = -math.atan2(sa, rx * ux + ry * uy + rz * uz)
    th3m = math.atan2(lx * x2x + ly * x2y + lz * x2z, -(lx * y2x + ly * y2y))
    th3 = p2 + _smooth(sa, half) * ((th3m - p2 + pi) % _TWO_PI - pi)
    c3, s3, c4, s4 = math.cos(th3), math.sin(th3), math.cos(th4), math.sin(th4)
    x3x, x3y, x3z = c3 * x2x + s3 * y2x, c3 * x2y + s3 * y2y, c3 * x2z
    z3x, z3y, z3z = s3 * x2x - c3 * y2x, s3 * x2y - c3 * y2y, s3 * x2z
    x4x, x4y, x4z = c4 * x3x + s4 * z2x, c4 * x3y + s4 * z2y, c4 * x3z + s4 * z2z
    z4x, z4y, z4z = c4 * z2x - s4 * x3x, c4 * z2y - s4 * x3y, c4 * z2z - s4 * x3z
    # wrist: M = R_4^T R_7 Rx(pi) = Rz(theta_5) Ry(-theta_6) Rz(theta_7), y4 = -z3
    m02 = -(x4x * z7x + x4y * z7y + x4z * z7z)
    m12 = z3x * z7x + z3y * z7y + z3z * z7z
    m22 = -(z4x * z7x + z4y * z7y + z4z * z7z)
    m00 = x4x * x7x + x4y * x7y + x4z * x7z
    m10 = -(z3x * x7x + z3y * x7y + z3z * x7z)
    m20 = z4x * x7x + z4y * x7y + z4z * x7z
    s6 = math.hypot(m02, m12)
    th6 = math.atan2(s6, m22)
    th5 = p4 + _smooth(s6, half) * ((math.atan2(-m12, -m02) - p4 + pi) % _TWO_PI - pi)
    c5, s5, c6 = math.cos(th5), math.sin(th5), math.cos(th6)
    th7 = math.atan2(c5 * m10 - s5 * m00, c6 * (c5 * m00 + s5 * m10) + s6 * m20)
    w = C_WINDOW
    q0 = (th1 - st[w]) % _TWO_PI + st[w]
    q2 = (th3 - st[w + 2]) % _TWO_PI + st[w + 2]
    q4 = (th5 - st[w + 4]) % _TWO_PI + st[w + 4]
    q6 = (th7 - st[w + 6]) % _TWO_PI + st[w + 6]
    if not (err <= st[C_LENGTH_TOL] and math.isfinite(q0 + th2 + q2 + th4 + q4 + th6 + q6)):
        return REJECTED
    q[0], q[1], q[2], q[3], q[4], q[5], q[6] = q0, th2, q2, th4, q4, th6, q6
    c[0], c[1], c[2], c[3], c[4], c[5], c[6] = c1, c2, c3, c4, c5, c6, math.cos(th7)
    s[0], s[1], s[2], s[3], s[4], s[5], s[6] = s1, s2, s3, s4, s5, s6, math.sin(th7)
    return SINGULAR if (rho < x1 or sa < x1 or s6 < x1) else 0


@njit(cache=True, nogil=True, error_model="numpy")
def chain_terms(
    c: np.ndarray,
    s: np.ndarray,
    origin: np.ndarray,
    st: np.ndarray,
    T: np.ndarray,
    J: np.ndarray,
    G: np.ndarray,
    z: np.ndarray,
    o: np.ndarray,
) -> None:  # pragma: no cover - compiled
    """Palm pose, J and d tau_g/dq of one configuration: :func:`components.chain` and
    :meth:`HumanArmKinematics._terms` on floats.

    From cos, sin of theta_1..7 (7,) and the shoulder position ``origin`` (3,) [m] writes the
    palm pose T (4, 4) in {b} (translation shifted by ``origin``), the geometric Jacobian J
    (6, 7) at the palm centre (linear rows first) and the symmetric gravity Hessian
    ``G[a, b] = u_a . z_b`` (a >= b) with ``u_a = (z_a.g) r_a - (r_a.g) z_a`` and the
    mass-weighted levers ``r_a = sum_{k >= a} m_k (com_k - o_a)``. ``z`` (7, 3) and ``o``
    (8, 3) receive the joint axes z_0..z_6 and the frame origins o_0..o_7 (relative to the
    shoulder).
    """
    l_u, l_l, l_h = st[C_LENGTHS], st[C_LENGTHS + 1], st[C_LENGTHS + 2]
    gx, gy, gz = st[C_GRAVITY], st[C_GRAVITY + 1], st[C_GRAVITY + 2]
    xx, xy, xz = 0.0, -1.0, 0.0  # R_B0, row 0 of Table I
    yx, yy, yz = -1.0, 0.0, 0.0
    zx, zy, zz = 0.0, 0.0, -1.0
    ox = oy = oz = 0.0
    R = np.empty((8, 3, 3))  # R[f, column, component]
    R[0, 0, 0], R[0, 0, 1], R[0, 0, 2] = xx, xy, xz
    R[0, 1, 0], R[0, 1, 1], R[0, 1, 2] = yx, yy, yz
    R[0, 2, 0], R[0, 2, 1], R[0, 2, 2] = zx, zy, zz
    o[0, 0] = o[0, 1] = o[0, 2] = 0.0
    for i in range(7):
        ci, si = c[i], s[i]
        if i == 2 or i == 4:  # o_i = o_{i-1} + d_i z_{i-1}
            di = l_u if i == 2 else l_l
            ox, oy, oz = ox + di * zx, oy + di * zy, oz + di * zz
        nx, ny, nz = ci * xx + si * yx, ci * xy + si * yy, ci * xz + si * yz
        tx, ty, tz = si * xx - ci * yx, si * xy - ci * yy, si * xz - ci * yz
        if i == 6:  # alpha = pi: y_i = t, z_i = -z_{i-1}
            yx, yy, yz, zx, zy, zz = tx, ty, tz, -zx, -zy, -zz
        elif i % 2 == 0:  # alpha = pi/2: y_i = z_{i-1}, z_i = t
            yx, yy, yz, zx, zy, zz = zx, zy, zz, tx, ty, tz
        else:  # alpha = -pi/2: y_i = -z_{i-1}, z_i = -t
            yx, yy, yz, zx, zy, zz = -zx, -zy, -zz, -tx, -ty, -tz
        xx, xy, xz = nx, ny, nz
        if i == 6:  # o_7 = o_6 + a_7 x_7
            ox, oy, oz = ox + l_h * xx, oy + l_h * xy, oz + l_h * xz
        f = i + 1
        R[f, 0, 0], R[f, 0, 1], R[f, 0, 2] = xx, xy, xz
        R[f, 1, 0], R[f, 1, 1], R[f, 1, 2] = yx, yy, yz
        R[f, 2, 0], R[f, 2, 1], R[f, 2, 2] = zx, zy, zz
        o[f, 0], o[f, 1], o[f, 2] = ox, oy, oz
    px, py, pz = ox, oy, oz
    for j in range(7):  # J = [z_j x (p - o_j); z_j]
        zx, zy, zz = R[j, 2, 0], R[j, 2, 1], R[j, 2, 2]
        z[j, 0], z[j, 1], z[j, 2] = zx, zy, zz
        dx, dy, dz = px - o[j, 0], py - o[j, 1], pz - o[j, 2]
        J[0, j] = zy * dz - zz * dy
        J[1, j] = zz * dx - zx * dz
        J[2, j] = zx * dy - zy * dx
        J[3, j], J[4, j], J[5, j] = zx, zy, zz
    U = np.empty((7, 3))
    Sx = Sy = Sz = 0.0
    for j in range(6, -1, -1):
        mk = st[C_MASS + j]
        ox, oy, oz = o[j, 0], o[j, 1], o[j, 2]
        if mk != 0.0:
            k = C_COM + 3 * j
            cx, cy, cz = st[k], st[k + 1], st[k + 2]
            f = j + 1
            Sx = Sx + mk * (ox + cx * R[f, 0, 0] + cy * R[f, 1, 0] + cz * R[f, 2, 0])
            Sy = Sy + mk * (oy + cx * R[f, 0, 1] + cy * R[f, 1, 1] + cz * R[f, 2, 1])
            Sz = Sz + mk * (oz + cx * R[f, 0, 2] + cy * R[f, 1, 2] + cz * R[f, 2, 2])
        M = st[C_DISTAL + j]
        rx, ry, rz = Sx - M * ox, Sy - M * oy, Sz - M * oz
        rg = rx * gx + ry * gy + rz * gz
        zgj = z[j, 0] * gx + z[j, 1] * gy + z[j, 2] * gz
        U[j, 0] = zgj * rx - rg * z[j, 0]
        U[j, 1] = zgj * ry - rg * z[j, 1]
        U[j, 2] = zgj * rz - rg * z[j, 2]
    for a in range(7):
        for b in range(a + 1):
            h = U[a, 0] * z[b, 0] + U[a, 1] * z[b, 1] + U[a, 2] * z[b, 2]
            G[a, b] = h
            G[b, a] = h
    for i in range(3):
        for col in range(3):
            T[i, col] = R[7, col, i]
        T[i, 3] = o[7, i] + origin[i]
        T[3, i] = 0.0
    T[3, 3] = 1.0


@njit(cache=True, nogil=True, error_model="numpy")
def add_load_derivative(
    z: np.ndarray, o: np.ndarray, f0: np.ndarray, G: np.ndarray
) -> None:  # pragma: no cover - compiled
    """``G += d(J^T f0)/dq`` for a wrench f0 = (F [N], m [N m]) (6,) fixed in {b} on the palm,
    from the joint axes z (7, 3) and the origins o (8, 3) (o_7 the palm):
    ``(z_a.F)(r_a.z_b) - (z_a.z_b)(r_a.F)`` for a >= b (mirrored) with ``r_a = o_7 - o_a``,
    plus the moment part ``z_a . (m x z_b)`` for a > b only."""
    Fx, Fy, Fz, mx, my, mz = f0[0], f0[1], f0[2], f0[3], f0[4], f0[5]
    for a in range(7):
        rx, ry, rz = o[7, 0] - o[a, 0], o[7, 1] - o[a, 1], o[7, 2] - o[a, 2]
        zF = z[a, 0] * Fx + z[a, 1] * Fy + z[a, 2] * Fz
        rF = rx * Fx + ry * Fy + rz * Fz
        for b in range(a + 1):
            rz_b = rx * z[b, 0] + ry * z[b, 1] + rz * z[b, 2]
            zz_b = z[a, 0] * z[b, 0] + z[a, 1] * z[b, 1] + z[a, 2] * z[b, 2]
            h = zF * rz_b - zz_b * rF
            if b < a:
                G[b, a] += h
                # m x z_b, dotted with z_a
                cx = my * z[b, 2] - mz * z[b, 1]
                cy = mz * z[b, 0] - mx * z[b, 2]
                cz = mx * z[b, 1] - my * z[b, 0]
                h += z[a, 0] * cx + z[a, 1] * cy + z[a, 2] * cz
            G[a, b] += h


# the one signature (C-contiguous float64 arrays, the markers possibly read-only): other
# arguments raise TypeError, never compile a new specialization inside the loop
_RO1 = nt.Array(nt.float64, 1, "C", readonly=True)
_RO2 = nt.Array(nt.float64, 2, "C", readonly=True)
_F1, _F2, _F3 = nt.float64[::1], nt.float64[:, ::1], nt.float64[:, :, ::1]
_FRAME_SIGNATURE = nt.int64(_RO1, _RO1, _RO1, _RO2, nt.float64, _F1, _F3, _F2, _F1, _F2)


@njit(_FRAME_SIGNATURE, cache=True, nogil=True, error_model="numpy")
def estimate_frame(
    sh: np.ndarray,
    el: np.ndarray,
    wr: np.ndarray,
    hand: np.ndarray,
    p_sum: float,
    st: np.ndarray,
    wk: np.ndarray,
    T: np.ndarray,
    q: np.ndarray,
    K: np.ndarray,
) -> int:  # pragma: no cover - compiled
    """One marker frame -> palm pose T (4, 4), q (7,) [rad] and K_c (6, 6) (unless
    NEEDS_MODEL); ``st[S_A_CC]`` the co-contraction index of ``p_sum`` = P_B + P_T.

    A held or rejected frame (see :func:`invert_arm_triangle`) evaluates the previous posture
    at the previous shoulder position; an accepted one becomes the new state. Returns the
    status bits HELD, SINGULAR, PROJECTED, REJECTED, NEEDS_MODEL, or MALFORMED alone (and
    nothing done) when a marker array has the wrong shape.
    """
    if sh.shape[0] != 3 or el.shape[0] != 3 or wr.shape[0] != 3 or hand.shape != (3, 3):
        return MALFORMED
    c = np.empty(7)
    s = np.empty(7)
    status = invert_arm_triangle(sh, el, wr, hand, st, c, s, q)
    if status & (HELD | REJECTED):
        for i in range(7):
            x = st[S_Q + i]
            q[i] = x
            c[i] = math.cos(x)
            s[i] = math.sin(x)
    else:
        for i in range(7):
            st[S_Q + i] = q[i]
        for i in range(3):
            st[S_SHOULDER + i] = sh[i]
    J = wk[W_J, :6, :]
    G = wk[W_G]
    z = np.empty((7, 3))
    o = np.empty((8, 3))
    chain_terms(c, s, st[S_SHOULDER : S_SHOULDER + 3], st, T, J, G, z, o)
    if st[C_HAS_F0] != 0.0:
        add_load_derivative(z, o, st[C_F0 : C_F0 + 6], G)
    a = 1.0 + st[C_C1] * math.tanh(0.5 * st[C_C2] * p_sum)  # eq. (10)
    st[S_A_CC] = a
    if st[C_EVAL_K] == 0.0:
        return status | NEEDS_MODEL
    Kbar = st[C_KBAR : C_KBAR + 49].reshape((7, 7))
    return status | stiffness(J, G, a, Kbar, st[C_SIG2], st[C_LAMBDA2], st[C_MIN_EIG], K)
