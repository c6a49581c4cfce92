"""Coarse alignment: attitude from the measured increments over a window (analytic, inertial).

**Stationary (analytic levelling and gyrocompassing).**  Over a window T_c the mean
specific force f and angular rate w in the body frame give the attitude by TRIAD:
down_b = -f/|f|, east_b = down_b x w / |.|, north_b = east_b x down_b, and
C_bn = [north_b east_b down_b]^T.  Its error covariance: ``estimation.alignment``.

**Moving (inertial-frame alignment).**  With a reference velocity v_n(t) (and position),
the velocity equation integrated in the inertially fixed frames b0 and n0 (the body and
navigation frames at the start of the window) reads

    C_b0^n0 alpha(t) = beta(t),   alpha = int C_b^b0 f_b dt,
    beta = C_n^n0 v - v(0) + int C_n^n0 (omega_ie x v - g) dt,

so C_b0^n0 is the rotation that best maps the alpha's onto the beta's (Wahba's problem,
solved by SVD); C_bn at the end of the window is C_n0^n C_b0^n0 C_b^b0.  Gravity turning
with the Earth makes the heading observable, as in gyrocompassing.  It also works
stationary (v = 0).
"""

import numpy as np
from numba import njit

from insbench import earth
from insbench.attitude import quat_to_dcm, rotvec_to_quat


def coarse_analytic(f_b, w_b):
    """C_bn from mean specific force f_b [m/s^2] and angular rate w_b [rad/s] (TRIAD)."""
    down = -np.asarray(f_b, dtype=float)
    down = down / np.linalg.norm(down)
    east = np.cross(down, w_b)
    east = east / np.linalg.norm(east)
    north = np.cross(east, down)
    return np.array([north, east, down])



@njit(cache=True)
def _alpha(dtheta, dv, block):
    """alpha at the end of every block of samples, and q_b0_b at the end (scalar-first)."""
    n = dtheta.shape[0] // block
    out = np.zeros((n, 3))
    q0, q1, q2, q3 = 1.0, 0.0, 0.0, 0.0
    a = np.zeros(3)
    for k in range(n * block):
        # rotate dv into b0 at the sample midpoint (first order in dtheta: sculling-size error)
        hx, hy, hz = 0.5 * dtheta[k, 0], 0.5 * dtheta[k, 1], 0.5 * dtheta[k, 2]
        vx = dv[k, 0] + hy * dv[k, 2] - hz * dv[k, 1]
        vy = dv[k, 1] + hz * dv[k, 0] - hx * dv[k, 2]
        vz = dv[k, 2] + hx * dv[k, 1] - hy * dv[k, 0]
        # C(q) v
        tx = 2.0 * (q2 * vz - q3 * vy)
        ty = 2.0 * (q3 * vx - q1 * vz)
        tz = 2.0 * (q1 * vy - q2 * vx)
        a[0] += vx + q0 * tx + (q2 * tz - q3 * ty)
        a[1] += vy + q0 * ty + (q3 * tx - q1 * tz)
        a[2] += vz + q0 * tz + (q1 * ty - q2 * tx)
        # q <- q (x) q(dtheta)
        x, y, z = dtheta[k, 0], dtheta[k, 1], dtheta[k, 2]
        a2 = x * x + y * y + z * z
        w = 1.0 - a2 / 8.0 + a2 * a2 / 384.0
        s = 0.5 - a2 / 48.0
        x, y, z = s * x, s * y, s * z
        q0, q1, q2, q3 = (q0 * w - q1 * x - q2 * y - q3 * z, q0 * x + q1 * w + q2 * z - q3 * y,
                          q0 * y - q1 * z + q2 * w + q3 * x, q0 * z + q1 * y - q2 * x + q3 * w)
        nq = np.sqrt(q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3)
        q0, q1, q2, q3 = q0 / nq, q1 / nq, q2 / nq, q3 / nq
        if (k + 1) % block == 0:
            out[(k + 1) // block - 1] = a
    return out, np.array([q0, q1, q2, q3])


@njit(cache=True)
def _chain(dq, q):
    """q (m, 4) <- the running Hamilton products q_k = dq_0 (x) dq_1 (x) ... (x) dq_k of dq
    (m, 4), as ``quat_mult`` forms each (not normalised: ``quat_to_dcm`` normalises)."""
    p0, p1, p2, p3 = 1.0, 0.0, 0.0, 0.0
    for k in range(dq.shape[0]):
        r0, r1, r2, r3 = dq[k, 0], dq[k, 1], dq[k, 2], dq[k, 3]
        p0, p1, p2, p3 = (p0 * r0 - p1 * r1 - p2 * r2 - p3 * r3, p0 * r1 + p1 * r0 + p2 * r3 - p3 * r2,
                          p0 * r2 - p1 * r3 + p2 * r0 + p3 * r1, p0 * r3 + p1 * r2 - p2 * r1 + p3 * r0)
        q[k, 0], q[k, 1], q[k, 2], q[k, 3] = p0, p1, p2, p3


def _rotate(C, x):
    """C_k x_k for C (m, 3, 3), x (m, 3), summed left to right in plain products: the order
    of the sums is then fixed (an einsum here failed the bit-for-bit test of the gravity
    grid's runs, tests/estimation/test_gravity_errors.py; the cause was not pinned down, and
    einsum does not promise an order of summation)."""
    return C[:, :, 0] * x[:, None, 0] + C[:, :, 1] * x[:, None, 1] + C[:, :, 2] * x[:, None, 2]


def coarse_inertial(dtheta, dv, dt, lat, h, v_n, block):
    """Inertial-frame coarse alignment over a window; returns C_bn at its end.

    dtheta, dv: measured increments (n, 3); lat, h, v_n: reference position and
    velocity at the window start and at the end of every ``block`` of samples
    (arrays of n // block + 1).
    """
    alpha, q_b0_b = _alpha(np.ascontiguousarray(dtheta), np.ascontiguousarray(dv), block)
    T = block * dt
    lat, h, v_n = np.asarray(lat, dtype=float), np.asarray(h, dtype=float), np.asarray(v_n, dtype=float)
    lat_mid, v_mid = 0.5 * (lat[:-1] + lat[1:]), 0.5 * (v_n[:-1] + v_n[1:])
    w_in = earth.omega_ie_n(lat_mid) + earth.omega_en_n(lat_mid, h[:-1], v_mid)  # (m, 3)
    q_n0_n = np.empty((lat_mid.shape[0], 4))
    _chain(rotvec_to_quat(w_in * T), q_n0_n)
    C = quat_to_dcm(q_n0_n)  # C_n^n0 at the end of every block
    # the integrand C_n^n0 (omega_ie x v - g) at the window start and every block's end,
    # integrated by the trapezoid block by block
    down = np.zeros_like(v_n)
    down[:, 2] = earth.gravity(lat, h)
    term = np.cross(earth.omega_ie_n(lat), v_n) - down
    Ct = np.concatenate([term[:1], _rotate(C, term[1:])])
    integral = np.cumsum(0.5 * T * (Ct[:-1] + Ct[1:]), axis=0)
    beta = _rotate(C, v_n[1:]) - v_n[0] + integral
    C = C[-1]
    # Wahba: C_b0^n0 = argmin sum |beta - C alpha|^2
    U, _, Vt = np.linalg.svd(beta.T @ alpha)
    D = np.diag([1.0, 1.0, np.linalg.det(U @ Vt)])
    C_b0n0 = U @ D @ Vt
    return C.T @ C_b0n0 @ quat_to_dcm(q_b0_b)
