"""Attitude representations and conversions, vectorised over leading axes.

Quaternions are scalar-first ``[w, x, y, z]`` and always unit.  ``q_bn`` and
``C_bn`` rotate body vectors into the navigation frame (see ``insbench.earth``
for the frames).  Euler angles are ZYX (yaw, pitch, roll): C_bn = Rz(yaw) Ry(pitch) Rx(roll).
Rotation vectors are axis * angle [rad]; ``rotvec_to_quat(r)`` is the rotation
exp([r x]).  The attitude error convention used everywhere (phi-angle,
Titterton & Weston 2004 sec. 12.3.1) is

    C_bn_computed = (I - [phi x]) C_bn_true,

so ``phi`` is a small rotation vector resolved in n (north, east, down tilt
and heading error); :func:`attitude_error` returns it.

The quaternion and rotation-vector conversions run as compiled loops over the rows of their
input (``_rows``): a filter calls them on a few dozen points at a time, where numpy's call
overhead was most of their cost.  Each loop does numpy's operations in numpy's order (no
fused multiply-adds; sums of squares left to right, as ``np.add.reduce`` on 3 or 4 terms), so
the numbers are numpy's: to the bit for the product and the normalisation, and where sin and
cos come from the C library as numpy's do here (a numpy with its own SIMD sin and cos may
differ in the last bit; tests/test_earth_attitude.py).
"""

import numpy as np
from numba import njit


def _rows(a, k):
    """(rows (N, k) float64 C-contiguous, leading shape) of a (..., k)."""
    a = np.asarray(a, dtype=float)
    return np.ascontiguousarray(a.reshape(-1, k)), a.shape[:-1]


def _broadcast_rows(p, q, k):
    """p and q (..., k) broadcast against each other, as rows: (P, Q (N, k), leading shape)."""
    p, q = np.asarray(p, dtype=float), np.asarray(q, dtype=float)
    shape = p.shape if p.shape == q.shape else np.broadcast_shapes(p.shape, q.shape)
    p = p if p.shape == shape else np.broadcast_to(p, shape)
    q = q if q.shape == shape else np.broadcast_to(q, shape)
    return (np.ascontiguousarray(p).reshape(-1, k), np.ascontiguousarray(q).reshape(-1, k),
            shape[:-1])


def skew(v):
    """Cross-product matrix [v x], shape (..., 3, 3)."""
    v = np.asarray(v, dtype=float)
    S = np.zeros(v.shape[:-1] + (3, 3))
    S[..., 0, 1], S[..., 0, 2] = -v[..., 2], v[..., 1]
    S[..., 1, 0], S[..., 1, 2] = v[..., 2], -v[..., 0]
    S[..., 2, 0], S[..., 2, 1] = -v[..., 1], v[..., 0]
    return S


@njit(cache=True, nogil=True, error_model="numpy")
def _normalize_rows(q, out):
    for i in range(q.shape[0]):
        n = np.sqrt(q[i, 0] * q[i, 0] + q[i, 1] * q[i, 1] + q[i, 2] * q[i, 2] + q[i, 3] * q[i, 3])
        for j in range(4):
            out[i, j] = q[i, j] / n


def quat_normalize(q):
    """q / |q| (..., 4)."""
    rows, shape = _rows(q, 4)
    out = np.empty_like(rows)
    _normalize_rows(rows, out)
    return out.reshape(shape + (4,))


def quat_conj(q):
    q = np.asarray(q, dtype=float)
    return q * np.array([1.0, -1.0, -1.0, -1.0])


@njit(cache=True, nogil=True, error_model="numpy")
def _mult_rows(p, q, out):
    for i in range(p.shape[0]):
        pw, px, py, pz = p[i, 0], p[i, 1], p[i, 2], p[i, 3]
        qw, qx, qy, qz = q[i, 0], q[i, 1], q[i, 2], q[i, 3]
        out[i, 0] = pw * qw - px * qx - py * qy - pz * qz
        out[i, 1] = pw * qx + px * qw + py * qz - pz * qy
        out[i, 2] = pw * qy - px * qz + py * qw + pz * qx
        out[i, 3] = pw * qz + px * qy - py * qx + pz * qw


def quat_mult(p, q):
    """Hamilton product p (x) q (apply q first, then p); p, q (..., 4), broadcast."""
    P, Q, shape = _broadcast_rows(p, q, 4)
    out = np.empty_like(P)
    _mult_rows(P, Q, out)
    return out.reshape(shape + (4,))


@njit(cache=True, nogil=True, inline="always")
def unit_quat_dcm_into(q, C):
    """C (3, 3) <- C_bn of the unit quaternion q (4,) (scalar first; not normalised here), for
    compiled code."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    C[0, 0], C[0, 1], C[0, 2] = 1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)
    C[1, 0], C[1, 1], C[1, 2] = 2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)
    C[2, 0], C[2, 1], C[2, 2] = 2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)


@njit(cache=True, nogil=True, error_model="numpy")
def _dcm_rows(q, C):
    for i in range(q.shape[0]):
        n = np.sqrt(q[i, 0] * q[i, 0] + q[i, 1] * q[i, 1] + q[i, 2] * q[i, 2] + q[i, 3] * q[i, 3])
        w, x, y, z = q[i, 0] / n, q[i, 1] / n, q[i, 2] / n, q[i, 3] / n
        C[i, 0, 0], C[i, 0, 1], C[i, 0, 2] = 1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)
        C[i, 1, 0], C[i, 1, 1], C[i, 1, 2] = 2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)
        C[i, 2, 0], C[i, 2, 1], C[i, 2, 2] = 2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)


def quat_to_dcm(q):
    """DCM of a quaternion (normalised first), shape (..., 3, 3)."""
    rows, shape = _rows(q, 4)
    C = np.empty((rows.shape[0], 3, 3))
    _dcm_rows(rows, C)
    return C.reshape(shape + (3, 3))


def dcm_to_quat(C):
    """Unit quaternion (w >= 0) of a DCM; robust branch per element (Shepperd's method)."""
    C = np.asarray(C, dtype=float)
    shape = C.shape[:-2]
    C = C.reshape(-1, 3, 3)
    tr = np.trace(C, axis1=1, axis2=2)
    d = np.stack([tr, C[:, 0, 0], C[:, 1, 1], C[:, 2, 2]], axis=1)
    k = np.argmax(d, axis=1)
    q = np.empty((C.shape[0], 4))
    for i in range(4):
        m = k == i
        c = C[m]
        if i == 0:
            s = 2.0 * np.sqrt(1.0 + tr[m])
            q[m] = np.stack([s / 4, (c[:, 2, 1] - c[:, 1, 2]) / s, (c[:, 0, 2] - c[:, 2, 0]) / s,
                             (c[:, 1, 0] - c[:, 0, 1]) / s], axis=1)
        else:
            a, b, e = [(0, 1, 2), (1, 2, 0), (2, 0, 1)][i - 1]
            s = 2.0 * np.sqrt(1.0 + c[:, a, a] - c[:, b, b] - c[:, e, e])
            v = np.empty((c.shape[0], 4))
            v[:, 0] = (c[:, e, b] - c[:, b, e]) / s
            v[:, 1 + a] = s / 4
            v[:, 1 + b] = (c[:, b, a] + c[:, a, b]) / s
            v[:, 1 + e] = (c[:, e, a] + c[:, a, e]) / s
            q[m] = v
    q *= np.where(q[:, :1] < 0, -1.0, 1.0)
    return q.reshape(shape + (4,))


def euler_to_dcm(yaw, pitch, roll):
    """C_bn = Rz(yaw) Ry(pitch) Rx(roll) [rad], shape (..., 3, 3)."""
    cy, sy = np.cos(yaw), np.sin(yaw)
    cp, sp = np.cos(pitch), np.sin(pitch)
    cr, sr = np.cos(roll), np.sin(roll)
    return np.stack(
        [
            np.stack([cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr], axis=-1),
            np.stack([sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr], axis=-1),
            np.stack([-sp, cp * sr, cp * cr], axis=-1),
        ],
        axis=-2,
    )


def euler_to_quat(yaw, pitch, roll):
    """q_bn for ZYX Euler angles [rad]."""
    cy, sy = np.cos(np.multiply(yaw, 0.5)), np.sin(np.multiply(yaw, 0.5))
    cp, sp = np.cos(np.multiply(pitch, 0.5)), np.sin(np.multiply(pitch, 0.5))
    cr, sr = np.cos(np.multiply(roll, 0.5)), np.sin(np.multiply(roll, 0.5))
    return np.stack(
        [
            cy * cp * cr + sy * sp * sr,
            cy * cp * sr - sy * sp * cr,
            cy * sp * cr + sy * cp * sr,
            sy * cp * cr - cy * sp * sr,
        ],
        axis=-1,
    )


def dcm_to_euler(C):
    """(yaw, pitch, roll) [rad] of C_bn; yaw in (-pi, pi]."""
    C = np.asarray(C, dtype=float)
    yaw = np.arctan2(C[..., 1, 0], C[..., 0, 0])
    pitch = -np.arcsin(np.clip(C[..., 2, 0], -1.0, 1.0))
    roll = np.arctan2(C[..., 2, 1], C[..., 2, 2])
    return yaw, pitch, roll


@njit(cache=True, nogil=True, error_model="numpy")
def _rotvec_to_quat_rows(rv, q):
    for i in range(rv.shape[0]):
        x, y, z = rv[i, 0], rv[i, 1], rv[i, 2]
        a2 = x * x + y * y + z * z
        a = np.sqrt(a2)
        if a < 1e-4:
            w, k = 1.0 - a2 / 8.0, 0.5 - a2 / 48.0
        else:
            w, k = np.cos(0.5 * a), np.sin(0.5 * a) / a
        q[i, 0] = w
        q[i, 1] = x * k
        q[i, 2] = y * k
        q[i, 3] = z * k


def rotvec_to_quat(rv):
    """Quaternion of the rotation vector rv [rad] (exact, series near zero); rv (..., 3)."""
    rows, shape = _rows(rv, 3)
    q = np.empty((rows.shape[0], 4))
    _rotvec_to_quat_rows(rows, q)
    return q.reshape(shape + (4,))


@njit(cache=True, nogil=True, error_model="numpy")
def _quat_to_rotvec_rows(q, rv):
    u = np.empty(4)
    for i in range(q.shape[0]):
        n = np.sqrt(q[i, 0] * q[i, 0] + q[i, 1] * q[i, 1] + q[i, 2] * q[i, 2] + q[i, 3] * q[i, 3])
        for j in range(4):
            u[j] = q[i, j] / n
        if u[0] < 0:  # the shorter way round: q and -q are the same rotation
            for j in range(4):
                u[j] = u[j] * -1.0
        s = np.sqrt(u[1] * u[1] + u[2] * u[2] + u[3] * u[3])
        if s < 1e-12:
            k = 2.0 / (u[0] if (u[0] >= 1e-300 or u[0] != u[0]) else 1e-300)
        else:
            k = 2.0 * np.arctan2(s, u[0]) / s
        for j in range(3):
            rv[i, j] = u[1 + j] * k


def quat_to_rotvec(q):
    """Rotation vector [rad] of a unit quaternion, angle in [0, pi]; q (..., 4)."""
    rows, shape = _rows(q, 4)
    rv = np.empty((rows.shape[0], 3))
    _quat_to_rotvec_rows(rows, rv)
    return rv.reshape(shape + (3,))


def attitude_error(q_computed, q_true):
    """phi [rad] in n with C_computed = (I - [phi x]) C_true (small-angle, exact for any size).

    phi is the rotation vector of C_true C_computed^T, i.e. of q_true (x) conj(q_computed).
    """
    return quat_to_rotvec(quat_mult(q_true, quat_conj(q_computed)))


def apply_attitude_correction(q_bn, phi):
    """Remove an estimated phi-angle error: C_bn <- exp([phi x]) C_bn_computed."""
    return quat_normalize(quat_mult(rotvec_to_quat(phi), q_bn))
