"""What an ideal strapdown IMU senses on a given true trajectory.

The ideal body-frame angular rate and specific force at an instant are

    omega_ib_b = omega_nb_b + C_bn^T (omega_ie_n + omega_en_n)
    f_b        = C_bn^T ( dv_n/dt + (2 omega_ie_n + omega_en_n) x v_n - g_n )

(Titterton & Weston 2004, eq. 3.71; Groves 2013, eq. 5.54), with dv_n/dt the
derivative of the NED velocity components and omega_nb_b from the ZYX Euler
rates.  A real IMU delivers their integrals over each sample interval, the
increments ``dtheta = int omega_ib_b dt`` and ``dv = int f_b dt`` [rad, m/s].

On a turntable (``truth.turntable``) the IMU senses omega_ib_i = C_bi^T omega_ib_b +
omega_bi_i and f_i = C_bi^T f_b, its own axes turned by the table's angles.

Accuracy of the increments (the bound for everything downstream): the motion
profile is analytic between breakpoints (start and end of a turn, of a speed
change, of a table piece: a slew, a dwell, a reversal), so ``trajectory.propagate`` splits every sample interval at the
breakpoints and integrates each smooth piece with two-point Gauss-Legendre
quadrature (exact for cubics; error h^5 f''''/4320 per piece).  For the
motions of the paper (turn rates up to 13 deg/s, 10 kn, sea-state roll 5 deg
at 10 s) the per-sample quadrature error is below 1e-15 rad and 1e-14 m/s, far
below double-precision rounding of the increments themselves.  On a turntable the
table's pieces split the samples too; its ramps (``truth.turntable.Pieces``) are integrated in
``trajectory.RAMP_SPLIT`` pieces per sample, which keeps them below 1e-16 rad per sample
for ramps to 10 deg/s at 10 deg/s^2 (tests/truth/test_turntable.py checks a constant-rate table in closed form
and the round trip through the strapdown to 1e-3 m in 24 h).  The latitude at
a node is predicted to first order from the start of its piece (error about
(v dt)^2 / R^2, i.e. 1e-17 rad), and enters only through gravity, the radii
and the Earth rate; those, and the sines and cosines of heading and latitude,
are expanded about anchors that move with the ship (see the kernels of
``insbench.truth.trajectory``), at the rounding level of double precision.  Tests in
``tests/truth/test_trajectory_imu.py`` check the increments against scipy's adaptive
quadrature of the differenced truth and, after 20 h, against a plain numpy
evaluation; ``tests/ins/test_strapdown.py`` checks the round trip through the strapdown.
"""

import numpy as np
from numba import njit

from insbench.earth import OMEGA_IE


@njit(cache=True, inline="always")
def ideal_imu(cy, sy, yaw_dot, cp, sp, pitch_dot, cr, sr, roll_dot, level,
              v_N, v_E, v_D, a_N, a_E, a_D, sin_lat, cos_lat, h, R_N, R_E, g):
    """Ideal (omega_ib_b, f_b) and geodetic rates (lat_dot, lon_dot) at one instant.

    Attitude enters as cosine and sine of yaw, pitch and roll (ZYX Euler);
    ``level`` (pitch and roll identically zero) skips the pitch and roll stages.
    The Earth model enters as the radii R_N, R_E [m] and normal gravity g [m/s^2]
    at the instant's latitude and height h [m].
    Vectors go from n to b one Euler rotation at a time, C_bn^T = Rx^T Ry^T Rz^T,
    and each Euler rate joins at the stage whose axis it turns about:

        omega_ib_b = Rx^T (Ry^T (Rz^T omega_in_n + [0, 0, yaw_dot]) + [0, pitch_dot, 0])
                     + [roll_dot, 0, 0]

    Returns a 8-tuple: wx, wy, wz [rad/s], fx, fy, fz [m/s^2], lat_dot, lon_dot [rad/s].
    """
    k_N = 1.0 / (R_N + h)
    k_E = 1.0 / (R_E + h)
    sec_lat = 1.0 / cos_lat
    # omega_ie_n and omega_en_n (NED)
    wie_N = OMEGA_IE * cos_lat
    wie_D = -OMEGA_IE * sin_lat
    wen_N = v_E * k_E
    wen_E = -v_N * k_N
    wen_D = -wen_N * sin_lat * sec_lat
    # specific force in n: a + (2 wie + wen) x v - g
    cx = 2.0 * wie_N + wen_N
    cz = 2.0 * wie_D + wen_D
    fN = a_N + (wen_E * v_D - cz * v_E)
    fE = a_E + (cz * v_N - cx * v_D)
    fD = a_D + (cx * v_E - wen_E * v_N) - g
    # heading stage, then pitch and roll stages
    wx, wy, wz = rz_t(cy, sy, wie_N + wen_N, wen_E, wie_D + wen_D)
    fx, fy, fz = rz_t(cy, sy, fN, fE, fD)
    wz += yaw_dot
    if not level:
        wx, wy, wz = _ry_t(cp, sp, wx, wy, wz)
        fx, fy, fz = _ry_t(cp, sp, fx, fy, fz)
        wx, wy, wz = rx_t(cr, sr, wx, wy + pitch_dot, wz)
        fx, fy, fz = rx_t(cr, sr, fx, fy, fz)
        wx += roll_dot
    return wx, wy, wz, fx, fy, fz, v_N * k_N, v_E * k_E * sec_lat


@njit(cache=True, inline="always")
def rz_t(c, s, x, y, z):
    """Rz(yaw)^T [x, y, z]."""
    return c * x + s * y, c * y - s * x, z


@njit(cache=True, inline="always")
def _ry_t(c, s, x, y, z):
    """Ry(pitch)^T [x, y, z]."""
    return c * x - s * z, y, s * x + c * z


@njit(cache=True, inline="always")
def rx_t(c, s, x, y, z):
    """Rx(roll)^T [x, y, z]."""
    return x, c * y + s * z, c * z - s * y


class TruthStream:
    """Exact IMU increments of a trajectory, delivered chunk by chunk.

    Samples are ``dt`` apart starting at t = 0: increment k integrates over
    [k dt, (k+1) dt].  ``next(n)`` returns ``(dtheta, dv, truth)`` for the next
    ``n`` samples, where ``truth`` holds the true state (see
    ``trajectory.TRUTH_COLUMNS``) at the end of every ``out_every``-th sample,
    counted from t = 0 (so epochs do not depend on the chunk size).  ``table``: a
    ``truth.turntable.Schedule`` between ship and IMU: the increments are then the IMU's, in
    its axes and with the table's rate (the records stay the ship's).

    ``frames``: ``next_with_frames`` also gives the IMU's attitude at each sample's
    midpoint (for the gravity field's increments, ``truth.gravity.AlongTrack``).
    """

    def __init__(self, trajectory, dt, out_every=1, table=None, frames=False):
        self.trajectory = trajectory
        self.dt = float(dt)
        self.out_every = int(out_every)
        self.table = table
        self.frames = bool(frames)
        self.k = 0  # samples delivered so far
        self._state = trajectory.initial_state()
        self._C_last = None  # the ship's C_bn at the end of the last sample delivered

    @property
    def time(self):
        return self.k * self.dt

    def next(self, n):
        """(dtheta (n, 3), dv (n, 3), truth (records, 10)) of the next n samples."""
        if self.frames:  # the same numbers, the attitude kept for the next chunk's frames
            return self.next_with_frames(n)[:3]
        dtheta = np.empty((n, 3))
        dv = np.empty((n, 3))
        truth = self.trajectory.propagate_samples(
            self._state, self.k, n, self.dt, self.out_every, dtheta, dv, self.table)
        self.k += n
        return dtheta, dv, truth

    def next_with_frames(self, n):
        """``next(n)`` and, with ``frames``, C (n, 3, 3) the IMU's attitude at each sample's
        midpoint (C_bn, or on the table C_bn C_bi), else None.

        C_bn at a midpoint is the mean of the attitudes at the sample's ends, off by the
        chord of the sample's rotation theta, theta^2 / 8 (6e-7 at 13 deg/s and 100 Hz);
        the truth is propagated with a record at every sample for it (the increments do
        not depend on where records are taken) and the records at ``out_every`` kept.
        """
        if not self.frames:
            return self.next(n) + (None,)
        k0 = self.k
        dtheta, dv = np.empty((n, 3)), np.empty((n, 3))
        every = self.trajectory.propagate_samples(self._state, k0, n, self.dt, 1, dtheta, dv, self.table)
        self.k += n
        C_end = self.trajectory.records_dcm(every)
        C_first = self.trajectory.C_bn0 if self._C_last is None else self._C_last
        C = 0.5 * (C_end + np.concatenate([C_first[None], C_end[:-1]]))
        self._C_last = C_end[-1]
        if self.table is not None:
            C = C @ self.table.frame(self.dt * (k0 + 0.5 + np.arange(n)))[0]
        first = (-(k0 + 1)) % self.out_every
        return dtheta, dv, every[first::self.out_every], C
