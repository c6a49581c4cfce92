"""WGS-84 Earth model: constants, radii of curvature, normal gravity, rates.

Frames (stated once for the whole package):

* ``e``  Earth-centred Earth-fixed; ``i`` inertial (coincides with ``e`` at t=0).
* ``n``  local navigation frame, **NED** (north, east, down), attached to the
  geodetic position (latitude L, longitude lambda, ellipsoidal height h).
* ``b``  body frame, **FRD** (forward, right, down).
* ``C_bn`` is the DCM from b to n (v_n = C_bn @ v_b); ``q_bn`` the same
  rotation as a scalar-first unit quaternion.  Attitude is given as ZYX Euler
  angles (heading/yaw clockwise from north, pitch nose up, roll right wing
  down): C_bn = Rz(yaw) Ry(pitch) Rx(roll).

Angles in rad, lengths in m, times in s.  Gravity is the Somigliana normal
gravity with the second-order height correction (Groves 2013, eqs 2.134 and
2.139); it points along the ellipsoid normal, i.e. along n's down axis (the
small north component above the ellipsoid, about 1e-8 g per metre, is
neglected the same way in the truth and in the mechanization).
"""

import numpy as np

A = 6378137.0  #: semi-major axis [m]
F = 1.0 / 298.257223563  #: flattening
E2 = F * (2.0 - F)  #: first eccentricity squared
B = A * (1.0 - F)  #: semi-minor axis [m]
OMEGA_IE = 7.292115e-5  #: Earth rotation rate [rad/s]
GM = 3.986004418e14  #: gravitational constant [m^3/s^2]
GAMMA_E = 9.7803253359  #: normal gravity at the equator [m/s^2]
K_SOMIGLIANA = 0.00193185265241  #: Somigliana constant
M_RATIO = OMEGA_IE**2 * A**2 * B / GM  #: omega^2 a^2 b / GM
#: the NED mechanization divides by cos(lat) (transport rate, longitude rate): refused
#: beyond this latitude [deg], where 1/cos L exceeds 57 and the longitude rate is
#: ill-conditioned (the scenario checks it at the start point and along the whole track)
MAX_LAT_DEG = 89.0

#: sidereal day, Schuler and Foucault periods are derived from these in tests.


def radii(lat):
    """Meridian and transverse radii of curvature R_N, R_E [m] at latitude [rad]."""
    s2 = np.sin(lat) ** 2
    w = 1.0 - E2 * s2
    R_E = A / np.sqrt(w)
    R_N = R_E * (1.0 - E2) / w
    return R_N, R_E


def gravity(lat, h):
    """Normal gravity magnitude [m/s^2] at latitude [rad], height h [m] (down in NED)."""
    s2 = np.sin(lat) ** 2
    g0 = GAMMA_E * (1.0 + K_SOMIGLIANA * s2) / np.sqrt(1.0 - E2 * s2)
    return g0 * (1.0 - 2.0 / A * (1.0 + F + M_RATIO - 2.0 * F * s2) * h + 3.0 * h**2 / A**2)


def omega_ie_n(lat):
    """Earth rate in NED [rad/s], shape (..., 3)."""
    lat = np.asarray(lat, dtype=float)
    return np.stack([OMEGA_IE * np.cos(lat), np.zeros_like(lat), -OMEGA_IE * np.sin(lat)], axis=-1)


def omega_en_n(lat, h, v_n):
    """Transport rate in NED [rad/s] for NED velocity v_n (..., 3)."""
    v_n = np.asarray(v_n, dtype=float)
    R_N, R_E = radii(lat)
    return np.stack(
        [
            v_n[..., 1] / (R_E + h),
            -v_n[..., 0] / (R_N + h),
            -v_n[..., 1] * np.tan(lat) / (R_E + h),
        ],
        axis=-1,
    )


def schuler_omega(lat, h=0.0):
    """Schuler angular frequency sqrt(g/R) [rad/s] with R the Gaussian mean radius."""
    R_N, R_E = radii(lat)
    return np.sqrt(gravity(lat, h) / np.sqrt((R_N + h) * (R_E + h)))


# --- scalar kernels for compiled code (same constants, same formulas) -------
from numba import njit  # noqa: E402


_2_A, _3_A2 = 2.0 / A, 3.0 / (A * A)  # constants, so that the kernels multiply


@njit(cache=True, inline="always")
def height_factor(s2, h):
    """g(L, h) / g(L, 0) to second order in h (Groves 2013, eq. 2.139); s2 = sin^2 L."""
    return 1.0 - _2_A * (1.0 + F + M_RATIO - 2.0 * F * s2) * h + _3_A2 * h * h


@njit(cache=True, inline="always")
def radii_gravity(sin_lat, h):
    """(R_N, R_E, g) for sin(latitude) and height: the compiled twin of radii()/gravity()."""
    s2 = sin_lat * sin_lat
    w = 1.0 - E2 * s2
    rw = 1.0 / np.sqrt(w)
    R_E = A * rw
    R_N = R_E * (1.0 - E2) / w
    g0 = GAMMA_E * (1.0 + K_SOMIGLIANA * s2) * rw
    return R_N, R_E, g0 * height_factor(s2, h)


@njit(cache=True, inline="always")
def radii_gravity_slopes(sin_lat, cos_lat):
    """(R_N, R_E, g_0) on the ellipsoid and their latitude derivatives (dR_N, dR_E, dg_0) [per rad].

    With w = 1 - e^2 sin^2 L:  R_E ~ w^(-1/2), R_N ~ w^(-3/2), so
    dR_E/dL = R_E q, dR_N/dL = 3 R_N q with q = e^2 sin L cos L / w, and
    dg_0/dL = g_0 (2 k sin L cos L / (1 + k sin^2 L) + q) for the Somigliana form.
    """
    s2 = sin_lat * sin_lat
    R_N, R_E, g0 = radii_gravity(sin_lat, 0.0)
    sc = sin_lat * cos_lat
    q = E2 * sc / (1.0 - E2 * s2)
    dg0 = g0 * (2.0 * K_SOMIGLIANA * sc / (1.0 + K_SOMIGLIANA * s2) + q)
    return R_N, R_E, g0, 3.0 * R_N * q, R_E * q, dg0
