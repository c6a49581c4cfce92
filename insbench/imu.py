"""What an ideal strapdown IMU senses on a given true trajectory.

The ideal body-frame angular rate and specific force at an instant are

    omega_ib_b = omega_nb_b + C_bn^T (omega_ie_n + omega_en_n)
    f_b        = C_bn^T ( dv_n/dt + (2 omega_ie_n + omega_en_n) x v_n - g_n )

(Titterton & Weston 2004, eq. 3.71; Groves 2013, eq. 5.54), with dv_n/dt the
derivative of the NED velocity components and omega_nb_b from the ZYX Euler
rates.  A real IMU delivers their integrals over each sample interval, the
increments ``dtheta = int omega_ib_b dt`` and ``dv = int f_b dt`` [rad, m/s].

Accuracy of the increments (the bound for everything downstream): the motion
profile is analytic between breakpoints (start and end of a turn, of a speed
change), so ``trajectory.propagate`` splits every sample interval at the
breakpoints and integrates each smooth piece with two-point Gauss-Legendre
quadrature (exact for cubics; error h^5 f''''/4320 per piece).  For the
motions of the paper (turn rates up to 13 deg/s, 10 kn, sea-state roll 5 deg
at 10 s) the per-sample quadrature error is below 1e-15 rad and 1e-14 m/s, far
below double-precision rounding of the increments themselves.  The latitude at
a node is predicted to first order from the start of its piece (error about
(v dt)^2 / R^2, i.e. 1e-17 rad), and enters only through gravity, the radii
and the Earth rate.  Tests in ``tests/test_imu.py`` check the increments
against scipy's adaptive quadrature and the round trip through the strapdown.
"""

import numpy as np
from numba import njit

from . import earth
from .earth import OMEGA_IE


@njit(cache=True, inline="always")
def ideal_imu(cy_, sy_, yaw_dot, cp, sp, pitch_dot, cr, sr, roll_dot,
              v_N, v_E, v_D, a_N, a_E, a_D, sin_lat, cos_lat, h):
    """Ideal (omega_ib_b, f_b) and geodetic rates (lat_dot, lon_dot) at one instant.

    Attitude enters as cosine and sine of yaw, pitch and roll (ZYX Euler).
    Returns a 8-tuple: wx, wy, wz [rad/s], fx, fy, fz [m/s^2], lat_dot, lon_dot [rad/s].
    """
    R_N, R_E, g = earth.radii_gravity(sin_lat, h)
    tan_lat = sin_lat / cos_lat
    # omega_ie_n and omega_en_n (NED)
    wie_N = OMEGA_IE * cos_lat
    wie_D = -OMEGA_IE * sin_lat
    wen_N = v_E / (R_E + h)
    wen_E = -v_N / (R_N + h)
    wen_D = -v_E * tan_lat / (R_E + h)
    # specific force in n: a + (2 wie + wen) x v - g
    cx = 2.0 * wie_N + wen_N
    cy = wen_E
    cz = 2.0 * wie_D + wen_D
    fN = a_N + (cy * v_D - cz * v_E)
    fE = a_E + (cz * v_N - cx * v_D)
    fD = a_D + (cx * v_E - cy * v_N) - g
    # C_bn = Rz(yaw) Ry(pitch) Rx(roll)
    c00 = cy_ * cp
    c01 = cy_ * sp * sr - sy_ * cr
    c02 = cy_ * sp * cr + sy_ * sr
    c10 = sy_ * cp
    c11 = sy_ * sp * sr + cy_ * cr
    c12 = sy_ * sp * cr - cy_ * sr
    c20 = -sp
    c21 = cp * sr
    c22 = cp * cr
    # omega_in_n resolved in b, plus omega_nb_b from the Euler rates
    win_N = wie_N + wen_N
    win_E = wen_E
    win_D = wie_D + wen_D
    wx = c00 * win_N + c10 * win_E + c20 * win_D + roll_dot - yaw_dot * sp
    wy = c01 * win_N + c11 * win_E + c21 * win_D + pitch_dot * cr + yaw_dot * sr * cp
    wz = c02 * win_N + c12 * win_E + c22 * win_D - pitch_dot * sr + yaw_dot * cr * cp
    fx = c00 * fN + c10 * fE + c20 * fD
    fy = c01 * fN + c11 * fE + c21 * fD
    fz = c02 * fN + c12 * fE + c22 * fD
    return wx, wy, wz, fx, fy, fz, v_N / (R_N + h), v_E / ((R_E + h) * cos_lat)


class TruthStream:
    """Exact IMU increments of a trajectory, delivered chunk by chunk.

    Samples are ``dt`` apart starting at t = 0: increment k integrates over
    [k dt, (k+1) dt].  ``next(n)`` returns ``(dtheta, dv, truth)`` for the next
    ``n`` samples, where ``truth`` holds the true state (see
    ``trajectory.TRUTH_COLUMNS``) at the end of every ``out_every``-th sample,
    counted from t = 0 (so epochs do not depend on the chunk size).
    """

    def __init__(self, trajectory, dt, out_every=1):
        self.trajectory = trajectory
        self.dt = float(dt)
        self.out_every = int(out_every)
        self.k = 0  # samples delivered so far
        self._pos = np.array([trajectory.lat0, trajectory.lon0])

    @property
    def time(self):
        return self.k * self.dt

    def next(self, n):
        dtheta = np.empty((n, 3))
        dv = np.empty((n, 3))
        truth = self.trajectory.propagate_samples(
            self._pos, self.k, n, self.dt, self.out_every, dtheta, dv)
        self.k += n
        return dtheta, dv, truth
