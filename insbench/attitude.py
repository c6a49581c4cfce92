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
"""

import numpy as np


def skew(v):
    """Cross-product matrix [v x], shape (..., 3, 3)."""
    v = np.asarray(v, dtype=float)
    S = np.zeros(v.shape[:-1] + (3, 3))
    S[..., 0, 1], S[..., 0, 2] = -v[..., 2], v[..., 1]
    S[..., 1, 0], S[..., 1, 2] = v[..., 2], -v[..., 0]
    S[..., 2, 0], S[..., 2, 1] = -v[..., 1], v[..., 0]
    return S


def quat_normalize(q):
    q = np.asarray(q, dtype=float)
    return q / np.sqrt(np.add.reduce(q * q, axis=-1, keepdims=True))  # np.linalg.norm's sum


def quat_conj(q):
    q = np.asarray(q, dtype=float)
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def quat_mult(p, q):
    """Hamilton product p (x) q (apply q first, then p)."""
    p = np.asarray(p, dtype=float)
    q = np.asarray(q, dtype=float)
    pw, px, py, pz = p[..., 0], p[..., 1], p[..., 2], p[..., 3]
    qw, qx, qy, qz = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    out = np.empty(np.broadcast_shapes(p.shape, q.shape))
    out[..., 0] = pw * qw - px * qx - py * qy - pz * qz
    out[..., 1] = pw * qx + px * qw + py * qz - pz * qy
    out[..., 2] = pw * qy - px * qz + py * qw + pz * qx
    out[..., 3] = pw * qz + px * qy - py * qx + pz * qw
    return out


def quat_to_dcm(q):
    """DCM of a unit quaternion, shape (..., 3, 3)."""
    q = quat_normalize(q)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    C = np.empty(q.shape[:-1] + (3, 3))
    C[..., 0, 0], C[..., 0, 1], C[..., 0, 2] = 1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)
    C[..., 1, 0], C[..., 1, 1], C[..., 1, 2] = 2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)
    C[..., 2, 0], C[..., 2, 1], C[..., 2, 2] = 2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)
    return C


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


def rotvec_to_quat(rv):
    """Quaternion of the rotation vector rv [rad] (exact, series near zero)."""
    rv = np.asarray(rv, dtype=float)
    a2 = np.add.reduce(rv * rv, axis=-1)
    a = np.sqrt(a2)
    small = a < 1e-4
    safe = np.where(small, 1.0, a)
    k = np.where(small, 0.5 - a2 / 48.0, np.sin(0.5 * safe) / safe)
    q = np.empty(rv.shape[:-1] + (4,))
    q[..., 0] = np.where(small, 1.0 - a2 / 8.0, np.cos(0.5 * safe))
    q[..., 1:] = rv * k[..., None]
    return q


def quat_to_rotvec(q):
    """Rotation vector [rad] of a unit quaternion, angle in [0, pi]."""
    q = quat_normalize(q)
    q = q * np.where(q[..., :1] < 0, -1.0, 1.0)
    v = q[..., 1:]
    s = np.sqrt(np.add.reduce(v * v, axis=-1))  # np.linalg.norm's sum
    angle = 2.0 * np.arctan2(s, q[..., 0])
    k = np.where(s < 1e-12, 2.0 / np.maximum(q[..., 0], 1e-300), angle / np.where(s < 1e-12, 1.0, s))
    return q[..., 1:] * k[..., None]


def attitude_error(q_computed, q_true):
    """phi [rad] in n with C_computed = (I - [phi x]) C_true (small-angle, exact for any size).

    phi is the rotation vector of C_true C_computed^T, i.e. of q_true (x) conj(q_computed).
    """
    return quat_to_rotvec(quat_mult(q_true, quat_conj(q_computed)))


def apply_attitude_correction(q_bn, phi):
    """Remove an estimated phi-angle error: C_bn <- exp([phi x]) C_bn_computed."""
    return quat_normalize(quat_mult(rotvec_to_quat(phi), q_bn))
