"""True ship trajectories: motion profiles and their exact propagation.

A :class:`MotionProfile` is a start point, a heading profile made of
segments, a speed-over-ground profile and an optional sea state.  Segments are
compiled into *pieces* on which every quantity is analytic,

    x(t) = c0 + c1 tau + c2 tau^2 + amp sin(omega tau + phase),  tau = t - t0,

so that velocity, acceleration, attitude and Euler rates are exact at any
time, and the only integrals (position on the ellipsoid, IMU increments) are
taken piece by piece with Gauss-Legendre quadrature (see ``insbench.truth.ideal_imu``).

Conventions: NED velocity, ZYX attitude (see ``insbench.earth``).  The ship
moves along its heading (no crab angle): v_N = s cos(yaw), v_E = s sin(yaw),
where s is the speed over ground; heave h(t) is the height above the start
height (v_D = -dh/dt); roll and pitch are sums of sinusoids.  All inputs are SI
(rad, rad/s, s, m/s, m); convert field units with ``insbench.units``.
"""

from dataclasses import dataclass, field
import math

import numpy as np
from numba import njit

from insbench import earth
from insbench.truth import turntable
from insbench.truth.ideal_imu import rx_t, rz_t, ideal_imu
from insbench.truth.turntable import kernel_args as table_kernel_args

#: columns of a truth record
TRUTH_COLUMNS = ("t", "lat", "lon", "h", "v_N", "v_E", "v_D", "yaw", "pitch", "roll")
T, LAT, LON, H, VN, VE, VD, YAW, PITCH, ROLL = range(10)
VEL = slice(VN, VD + 1)  #: v_n columns

# ---------------------------------------------------------------- segments


@dataclass(frozen=True)
class Hold:
    """Hold the current heading (or speed) for ``duration`` [s]."""
    duration: float


@dataclass(frozen=True)
class Turn:
    """Turn at constant ``rate`` [rad/s, positive clockwise] for ``duration`` [s]."""
    rate: float
    duration: float


@dataclass(frozen=True)
class TurnBy:
    """Turn by ``angle`` [rad, sign = sense] at the constant rate ``|rate|`` [rad/s]."""
    angle: float
    rate: float

    @property
    def duration(self):
        return abs(self.angle) / abs(self.rate)


@dataclass(frozen=True)
class Swing:
    """Swing about the current heading with amplitude ``amplitude`` [rad] and ``period`` [s].

    ``wave="triangle"``: constant rate +-4 amplitude/period, starting towards
    positive (clockwise); ``wave="sine"``: amplitude sin(2 pi tau/period).
    ``drift_rate`` [rad/s] adds a steady turn on top (for example 360 deg/48 h).
    The swing is cut after ``duration`` [s] (default: a whole number of periods is
    not required).
    """
    amplitude: float
    period: float
    duration: float
    wave: str = "triangle"
    drift_rate: float = 0.0


@dataclass(frozen=True)
class Repeat:
    """Repeat ``segments`` ``count`` times."""
    segments: tuple
    count: int

    @property
    def duration(self):
        return self.count * sum(s.duration for s in self.segments)


@dataclass(frozen=True)
class Accelerate:
    """Change speed linearly to ``speed`` [m/s] over ``duration`` [s] (speed profile only)."""
    speed: float
    duration: float


@dataclass(frozen=True)
class Sinusoid:
    """amplitude sin(2 pi t / period + phase); amplitude in rad (roll, pitch) or m (heave)."""
    amplitude: float
    period: float
    phase: float = 0.0


@dataclass(frozen=True)
class SeaState:
    roll: tuple = ()
    pitch: tuple = ()
    heave: tuple = ()


@dataclass(frozen=True)
class MotionProfile:
    """Start point (lat, lon [rad], height [m]), initial heading and speed, and segments.

    After the last segment the heading (speed) is held for ever.
    """
    lat: float
    lon: float = 0.0
    height: float = 0.0
    heading: float = 0.0
    heading_segments: tuple = ()
    speed: float = 0.0
    speed_segments: tuple = ()
    sea: SeaState = field(default_factory=SeaState)


# ---------------------------------------------------------------- compile

_PIECE = 8  # t0, t1, c0, c1, c2, amp, omega, phase


def _flatten(segments):
    for s in segments:
        if isinstance(s, Repeat):
            for _ in range(int(s.count)):
                yield from _flatten(s.segments)
        else:
            yield s


def _heading_pieces(x0, segments):
    """Pieces of a heading (or speed) profile, continuous in value."""
    pieces = []
    t, x = 0.0, float(x0)

    def add(duration, c1, c2=0.0, amp=0.0, omega=0.0):
        nonlocal t, x
        if duration <= 0.0:
            return
        pieces.append([t, t + duration, x, c1, c2, amp, omega, 0.0])
        x = x + c1 * duration + c2 * duration**2 + amp * math.sin(omega * duration)
        t = t + duration

    for s in _flatten(segments):
        if isinstance(s, Hold):
            add(s.duration, 0.0)
        elif isinstance(s, Turn):
            add(s.duration, s.rate)
        elif isinstance(s, TurnBy):
            add(s.duration, math.copysign(abs(s.rate), s.angle))
        elif isinstance(s, Accelerate):
            add(s.duration, (s.speed - x) / s.duration)
        elif isinstance(s, Swing):
            _swing_pieces(s, add)
        else:
            raise TypeError(f"unknown motion segment {s!r}")
    pieces.append([t, np.inf, x, 0.0, 0.0, 0.0, 0.0, 0.0])
    return np.array(pieces, dtype=float)


def _swing_pieces(s, add):
    if s.wave == "sine":
        add(s.duration, s.drift_rate, amp=s.amplitude, omega=2.0 * math.pi / s.period)
        return
    if s.wave != "triangle":
        raise ValueError(f"swing wave must be 'triangle' or 'sine', not {s.wave!r}")
    rate = 4.0 * s.amplitude / s.period
    legs = [(s.period / 4, rate)] + [(s.period / 2, -rate), (s.period / 2, rate)] * int(
        math.ceil(s.duration / s.period) + 1)
    left = s.duration
    for d, r in legs:
        d = min(d, left)
        add(d, r + s.drift_rate)
        left -= d
        if left <= 0.0:
            break


def _sines(components):
    return np.array([[c.amplitude, 2.0 * math.pi / c.period, c.phase] for c in components],
                    dtype=float).reshape(-1, 3)


class Trajectory:
    """A compiled motion profile: exact kinematics and propagation of the true state."""

    def __init__(self, profile: MotionProfile):
        self.profile = profile
        self.lat0 = float(profile.lat)
        self.lon0 = float(profile.lon)
        self.h0 = float(profile.height)
        self.heading_pieces = _heading_pieces(profile.heading, profile.heading_segments)
        self.speed_pieces = _heading_pieces(profile.speed, profile.speed_segments)
        self.roll = _sines(profile.sea.roll)
        self.pitch = _sines(profile.sea.pitch)
        self.heave = _sines(profile.sea.heave)
        bp = np.concatenate([self.heading_pieces[:, 0], self.speed_pieces[:, 0]])
        self.breakpoints = np.append(np.unique(bp[bp > 0.0]), np.inf)
        if np.any(self.speed_pieces[:, 2] < -1e-9) or np.any(
                self.speed_pieces[:, 2] + self.speed_pieces[:, 3]
                * np.minimum(self.speed_pieces[:, 1] - self.speed_pieces[:, 0], 1e300) < -1e-9):
            raise ValueError("speed over ground must not be negative")

    @property
    def C_bn0(self):
        """True attitude C_bn at t = 0."""
        from insbench.attitude import euler_to_dcm
        t0 = self.at([0.0])[0]
        return euler_to_dcm(t0[YAW], t0[PITCH], t0[ROLL])

    @staticmethod
    def records_dcm(truth):
        """C_bn (N, 3, 3) of truth records (N, 10) (their yaw, pitch and roll)."""
        from insbench.attitude import euler_to_dcm
        return euler_to_dcm(truth[:, YAW], truth[:, PITCH], truth[:, ROLL])

    def euler_rates_at(self, times):
        """(yaw_dot, pitch_dot, roll_dot) [rad/s] at ``times`` [s], exact (the pieces' and
        sinusoids' derivatives), each (N,)."""
        t = np.asarray(times, dtype=float)
        p = self.heading_pieces
        i = np.clip(np.searchsorted(p[:, 0], t, side="right") - 1, 0, len(p) - 1)
        tau = t - p[i, 0]
        yaw_dot = p[i, 3] + 2.0 * p[i, 4] * tau + p[i, 5] * p[i, 6] * np.cos(p[i, 6] * tau + p[i, 7])

        def rate(s):
            return sum(a * w * np.cos(w * t + ph) for a, w, ph in s) + 0.0 * t
        return yaw_dot, rate(self.pitch), rate(self.roll)

    def body_rates_at(self, times, truth=None):
        """omega_nb^b [rad/s] (N, 3) at ``times``: the body's rate relative to the navigation
        frame, from the exact Euler rates (ZYX).  ``truth``: the records at those times, if
        already computed (``at``)."""
        truth = self.at(times) if truth is None else truth
        yd, pd, rd = self.euler_rates_at(times)
        sp, cp = np.sin(truth[:, PITCH]), np.cos(truth[:, PITCH])
        sr, cr = np.sin(truth[:, ROLL]), np.cos(truth[:, ROLL])
        return np.column_stack([rd - yd * sp, pd * cr + yd * sr * cp, -pd * sr + yd * cr * cp])

    def _args(self):
        return (self.heading_pieces, self.speed_pieces, self.roll, self.pitch, self.heave,
                self.breakpoints, self.h0)

    def initial_state(self):
        """Propagation state at t = 0: ([lat, lon, latitude anchor] [rad], trigonometric
        anchors (rows ``ANCHOR_ROWS`` then one per sea-state sinusoid, columns x, sin, cos))."""
        rows = N_ANCHOR_FIXED + len(self.roll) + len(self.pitch) + len(self.heave)
        return (np.array([self.lat0, self.lon0, self.lat0]),
                np.tile([0.0, 0.0, 1.0], (rows, 1)))

    def propagate_samples(self, state, k0, n, dt, out_every, dtheta, dv, table=None):
        """Advance the propagation ``state`` (``initial_state``) over samples k0..k0+n-1.

        Sample k integrates over [k dt, (k+1) dt].  Fills ``dtheta``/``dv``
        (n, 3) with the exact increments and returns the truth records (see
        ``TRUTH_COLUMNS``) at the end of every sample whose global index + 1 is
        a multiple of ``out_every``.  ``state`` is updated in place.
        ``table``: a ``truth.turntable.Schedule`` between ship and IMU; the increments are
        then the IMU's (its axes, the table's rate included), the records still the ship's.
        """
        first = (-(k0 + 1)) % out_every  # first local sample that ends an epoch
        n_out = 0 if first >= n else (n - 1 - first) // out_every + 1
        truth = np.empty((n_out, len(TRUTH_COLUMNS)))
        times = (k0 + np.arange(n + 1)) * dt
        _propagate(*state, times, first, out_every, *self._args(), True, dtheta, dv, truth,
                   *table_kernel_args(table))
        return truth

    def at(self, times, max_step=1.0):
        """Truth records at non-decreasing ``times`` >= 0 [s].

        Position is integrated from t = 0 on a grid no coarser than ``max_step``.
        """
        times = np.asarray(times, dtype=float)
        if times.ndim != 1 or np.any(np.diff(times) < 0) or (times.size and times[0] < 0):
            raise ValueError("times must be a 1-D non-decreasing array of t >= 0")
        t_end = times[-1] if times.size else 0.0
        grid = np.union1d(np.union1d(times, [0.0]), np.arange(0.0, t_end, max_step))
        n = len(grid) - 1
        truth = np.empty((n, len(TRUTH_COLUMNS)))
        dummy = np.empty((max(n, 1), 3))
        state = self.initial_state()
        start = np.empty((1, len(TRUTH_COLUMNS)))
        _record(start, 0, 0.0, self.lat0, self.lon0, self.heading_pieces, 0, self.speed_pieces, 0,
                self.roll, self.pitch, self.heave, self.h0, state[1])
        _propagate(*state, grid, 0, 1, *self._args(), False, dummy, dummy, truth,
                   *table_kernel_args(None))
        return np.concatenate([start, truth])[np.searchsorted(grid, times)]


# ---------------------------------------------------------------- kernels

_GL = 1.0 / math.sqrt(3.0)  # two-point Gauss-Legendre nodes at +-1/sqrt(3), weights 1
#: pieces per sample while the table ramps its rate: the ramp's sinusoid w (1 - cos(pi t / T)) / 2
#: has a fourth derivative up to w (pi / T)^4 / 2 (pi / T = 2 a / w for a peak acceleration a:
#: 3.3 rad/s at 6 deg/s and 10 deg/s^2, 6.4 rad/s^5), so two-point Gauss-Legendre over a whole
#: 10 ms sample errs by 1.5e-13 rad; in S pieces by S^-4 of that, 4e-17 rad per sample at S = 8
RAMP_SPLIT = 8.0


# Trigonometry near an anchor.  Every angle the kernels take sin and cos of
# (heading, pitch, roll, the phase of each sea-state sinusoid, latitude) changes
# little from one sample to the next, so instead of a libm call per Gauss node,
# sin and cos come from an anchor (x_a, sin x_a, cos x_a) and d = x - x_a:
#     sin x = sin x_a + (cos x_a sin d - sin x_a (1 - cos d)),   cos x alike,
# with sin d and 1 - cos d from their Taylor series to d^7 and d^8 (truncation
# below |d|^9/9! < 8e-20 for |d| <= NEAR, under one ulp).  An anchor moves to x
# (one libm call) when x is more than NEAR from it, the latitude anchor when the
# latitude is more than LAT_NEAR from it.  Anchors are part of the propagation
# state, so where a stream is cut into chunks changes no bit.
NEAR = 1.0 / 32.0  # [rad]
#: rows of the anchor table, followed by one row per sea-state sinusoid (roll, pitch, heave)
ANCHOR_ROWS = ("yaw", "pitch", "roll", "table_outer", "table_inner")
YAW_ROW, PITCH_ROW, ROLL_ROW, OUTER_ROW, INNER_ROW = range(5)
N_ANCHOR_FIXED = len(ANCHOR_ROWS)
_I6, _I12, _I20, _I30, _I42, _I56 = (1.0 / k for k in (6, 12, 20, 30, 42, 56))  # no divisions

# The Earth model near an anchor latitude: R_N, R_E and g_0 to first order in
# d = L - L_a, error |R''/R| d^2/2 with |R''/R| < 0.02.  In an IMU stream |d|
# stays below LAT_NEAR plus one sample (latitude moves about 1e-8 rad per 10 ms
# at 10 kn), so the error is below 1e-15 relative, at the rounding of R; the
# 1 s grid of ``Trajectory.at`` at 10 kn stays below 1e-14.  This keeps the
# square roots and divisions of the Earth model out of the sample loop.
LAT_NEAR = 2.0 ** -22  # [rad], 1.5 m


@njit(cache=True, inline="always")
def _sincos_near(x_a, sin_a, cos_a, x):
    """(sin x, cos x) from sin and cos of x_a, for |x - x_a| <= NEAR."""
    d = x - x_a
    d2 = d * d
    sin_d = d * (1.0 - d2 * _I6 * (1.0 - d2 * _I20 * (1.0 - d2 * _I42)))
    omc_d = 0.5 * d2 * (1.0 - d2 * _I12 * (1.0 - d2 * _I30 * (1.0 - d2 * _I56)))
    return sin_a + (cos_a * sin_d - sin_a * omc_d), cos_a - (sin_a * sin_d + cos_a * omc_d)


@njit(cache=True, inline="always")
def _sincos_at(tab, i, x):
    """(sin x, cos x) from anchor row i of tab = [[x_a, sin x_a, cos x_a], ...]; the row
    moves to x first when x is more than NEAR from it."""
    if abs(x - tab[i, 0]) > NEAR:
        tab[i, 0] = x
        tab[i, 1] = np.sin(x)
        tab[i, 2] = np.cos(x)
    return _sincos_near(tab[i, 0], tab[i, 1], tab[i, 2], x)


@njit(cache=True, inline="always")
def _lat_anchor(lat_a, h0):
    """Anchor (L_a, sin, cos, R_N, R_E, g_0, dR_N, dR_E, dg_0, 1/(R_N + h0)) at latitude L_a."""
    s_a, c_a = np.sin(lat_a), np.cos(lat_a)
    R_N, R_E, g0, dR_N, dR_E, dg0 = earth.radii_gravity_slopes(s_a, c_a)
    return (lat_a, s_a, c_a, R_N, R_E, g0, dR_N, dR_E, dg0, 1.0 / (R_N + h0))


@njit(cache=True, inline="always")
def _earth_near(an, lat, h):
    """(sin L, cos L, R_N, R_E, g) at latitude ``lat`` and height h from the anchor ``an``."""
    d = lat - an[0]
    s, c = _sincos_near(an[0], an[1], an[2], lat)
    g = (an[5] + an[8] * d) * earth.height_factor(s * s, h)
    return s, c, an[3] + an[6] * d, an[4] + an[7] * d, g


@njit(cache=True, inline="always")
def _piece(p, i):
    """Coefficients of piece p[i] as a tuple of floats (a value: no refcounting in hot loops)."""
    return (p[i, 0], p[i, 2], p[i, 3], p[i, 4], p[i, 5], p[i, 6], p[i, 7])


@njit(cache=True, inline="always")
def _poly(c, t):
    """Value and rate at t of a piece c = _piece(...) = (t0, c0, c1, c2, amp, omega, phase)."""
    tau = t - c[0]
    x = c[1] + tau * (c[2] + tau * c[3])
    xd = c[2] + 2.0 * c[3] * tau
    if c[4] != 0.0:
        arg = c[5] * tau + c[6]
        x += c[4] * np.sin(arg)
        xd += c[4] * c[5] * np.cos(arg)
    return x, xd


@njit(cache=True, inline="always")
def _sum_sines(s, t, tab, i0):
    """Value, rate and second derivative of a sum of sinusoids s = [[amp, omega, phase], ...].

    The phase of sinusoid k uses anchor row i0 + k of ``tab`` (``_sincos_at``).
    """
    x = 0.0
    xd = 0.0
    xdd = 0.0
    for i in range(s.shape[0]):
        a, w, ph = s[i, 0], s[i, 1], s[i, 2]
        sn, cs = _sincos_at(tab, i0 + i, w * t + ph)
        x += a * sn
        xd += a * w * cs
        xdd -= a * w * w * sn
    return x, xd, xdd


@njit(cache=True, inline="always")
def kinematics(t, hc, sc, roll, pitch, heave, h0, tab):
    """Exact truth kinematics at t, on the heading and speed pieces hc, sc (``_piece``) holding t.

    ``tab`` holds the trigonometric anchors (``ANCHOR_ROWS``; see ``_sincos_at``).

    Returns yaw, cos(yaw), sin(yaw), yaw_dot, pitch, pitch_dot, roll, roll_dot,
    v_N, v_E, v_D, a_N, a_E, a_D, h (SI; a = d/dt of the NED velocity components).
    """
    yaw, yaw_dot = _poly(hc, t)
    s, s_dot = _poly(sc, t)
    k = N_ANCHOR_FIXED
    r, r_dot, _ = _sum_sines(roll, t, tab, k)
    p, p_dot, _ = _sum_sines(pitch, t, tab, k + roll.shape[0])
    z, z_dot, z_ddot = _sum_sines(heave, t, tab, k + roll.shape[0] + pitch.shape[0])
    sy, cy = _sincos_at(tab, YAW_ROW, yaw)
    v_N = s * cy
    v_E = s * sy
    a_N = s_dot * cy - s * yaw_dot * sy
    a_E = s_dot * sy + s * yaw_dot * cy
    return yaw, cy, sy, yaw_dot, p, p_dot, r, r_dot, v_N, v_E, -z_dot, a_N, a_E, -z_ddot, h0 + z


@njit(cache=True, inline="always")
def _advance(pieces, i, t):
    """Index of the piece holding t, searching forward from i."""
    while pieces[i, 1] <= t:
        i += 1
    return i


@njit(cache=True, inline="always")
def _gauss_piece(u, w, lat, an, tab, hc, sc, roll, pitch, heave, h0, level, axes, tp):
    """Two-point Gauss-Legendre integrals over a smooth piece [u, w] of one sample.

    hc, sc: the heading and speed pieces (``_piece``) holding [u, w]; ``an``: the
    latitude anchor; ``tab``: the trigonometric anchors; ``lat``: the latitude at u;
    ``level``: no pitch and roll; ``axes``: the table's (0: none); tp: the table piece
    holding [u, w] (``turntable.piece``: its start, angles, rates and accelerations there).
    Returns the increments of lat and lon [rad], dtheta (3) [rad] and dv (3) [m/s] over
    the piece, in IMU axes: on a table, omega_ib_i = C_bi^T omega_ib_b + omega_bi_i and
    f_i = C_bi^T f_b with C_bi = Rz(A) Rx(B) (``truth.turntable``).
    """
    m = 0.5 * (u + w)
    hw = 0.5 * (w - u)
    dlat = dlon = dth0 = dth1 = dth2 = dv0 = dv1 = dv2 = 0.0
    for node in range(2):
        tn = m + (_GL if node else -_GL) * hw
        (_, cy, sy, yaw_dot, p, p_dot, r, r_dot, v_N, v_E, v_D,
         a_N, a_E, a_D, h) = kinematics(tn, hc, sc, roll, pitch, heave, h0, tab)
        cp, sp_, cr, sr = 1.0, 0.0, 1.0, 0.0
        if not level:
            sp_, cp = _sincos_at(tab, PITCH_ROW, p)
            sr, cr = _sincos_at(tab, ROLL_ROW, r)
        # latitude at the node to first order (see the insbench.truth.ideal_imu docstring)
        s_n, c_n, R_N, R_E, g = _earth_near(an, lat + (tn - u) * v_N * an[9], h)
        wx, wy, wz, fx, fy, fz, lat_dot, lon_dot = ideal_imu(
            cy, sy, yaw_dot, cp, sp_, p_dot, cr, sr, r_dot, level, v_N, v_E, v_D, a_N, a_E, a_D,
            s_n, c_n, h, R_N, R_E, g)
        if axes:  # through the table: Rx(B)^T Rz(A)^T, then the table's own rate
            d = tn - tp[turntable.TP_START]
            a_dot, b_dot = tp[turntable.TP_ADOT], tp[turntable.TP_BDOT]
            A, B = tp[turntable.TP_A] + d * a_dot, tp[turntable.TP_B] + d * b_dot
            w = tp[turntable.TP_FREQ]
            if w != 0.0:  # a ramp (sin, cos of its phase: rarely needed, no anchor)
                sw, cw = np.sin(w * d), np.cos(w * d)
                A += tp[turntable.TP_AAMP] * sw
                B += tp[turntable.TP_BAMP] * sw
                a_dot += tp[turntable.TP_AAMP] * w * cw
                b_dot += tp[turntable.TP_BAMP] * w * cw
            sa, ca = _sincos_at(tab, OUTER_ROW, A)
            wx, wy, wz = rz_t(ca, sa, wx, wy, wz)
            fx, fy, fz = rz_t(ca, sa, fx, fy, fz)
            if axes == 2:
                sb, cb = _sincos_at(tab, INNER_ROW, B)
                wx, wy, wz = rx_t(cb, sb, wx, wy, wz)
                fx, fy, fz = rx_t(cb, sb, fx, fy, fz)
                wx += b_dot
                wy += sb * a_dot
                wz += cb * a_dot
            else:
                wz += a_dot
        dlat += hw * lat_dot
        dlon += hw * lon_dot
        dth0 += hw * wx
        dth1 += hw * wy
        dth2 += hw * wz
        dv0 += hw * fx
        dv1 += hw * fy
        dv2 += hw * fz
    return dlat, dlon, dth0, dth1, dth2, dv0, dv1, dv2


@njit(cache=True, inline="always")
def _record(out, i, t, lat, lon, hp, ih, sp, isp, roll, pitch, heave, h0, tab):
    """Write the truth record at time t (hp[ih], sp[isp]: the pieces holding t)."""
    (yaw, _, _, _, p, _, r, _, v_N, v_E, v_D, _, _, _, h) = kinematics(
        t, _piece(hp, ih), _piece(sp, isp), roll, pitch, heave, h0, tab)
    out[i, 0] = t
    out[i, 1] = lat
    out[i, 2] = lon
    out[i, 3] = h
    out[i, 4] = v_N
    out[i, 5] = v_E
    out[i, 6] = v_D
    out[i, 7] = yaw
    out[i, 8] = p
    out[i, 9] = r


@njit(cache=True, nogil=True, _nrt=False, fastmath={"contract"})
def _propagate(state, tab, times, first, out_every, hp, sp, roll, pitch, heave, bps, h0,
               want_imu, dtheta, dv, truth, tlead, tpieces, tperiod, tstart, tlead_s, tnet, taxes):
    """Propagate over the intervals of ``times``; truth at every out_every-th end from first.

    Each interval is split at the breakpoints of the profile and of the table (tpieces ...
    taxes: ``turntable.kernel_args``; its pieces located from the time alone, so chunks
    do not matter) and every smooth piece integrated by ``_gauss_piece``.  ``state`` = [lat, lon, latitude anchor]
    and ``tab``, the trigonometric anchors (``Trajectory.initial_state``), are
    updated in place.  Compiled without reference counting (``_nrt=False``;
    nothing here allocates): numba would otherwise count references to the
    profile arrays at every sample, and those atomic operations cost more than
    the physics.  ``fastmath={"contract"}``
    only lets multiply-adds fuse (single rounding); nothing is reassociated.
    """
    lat, lon = state[0], state[1]
    an = _lat_anchor(state[2], h0)
    level = roll.shape[0] == 0 and pitch.shape[0] == 0
    ih = _advance(hp, 0, times[0])
    isp = _advance(sp, 0, times[0])
    j = 0
    io = 0
    c, k = turntable.locate(tlead, tpieces, tperiod, tstart, tlead_s, times[0])
    t_next = turntable.piece_start(tlead, tpieces, tperiod, tstart, tlead_s, c, k + 1)
    for i in range(len(times) - 1):
        u = times[i]
        b = times[i + 1]
        while bps[j] <= u:
            j += 1
        while t_next <= u:
            c, k = turntable.next_piece(tlead, tpieces, c, k)
            t_next = turntable.piece_start(tlead, tpieces, tperiod, tstart, tlead_s, c, k + 1)
        t0 = t1 = t2 = v0 = v1 = v2 = 0.0
        while u < b:
            tp = turntable.piece(tlead, tpieces, tperiod, tstart, tlead_s, tnet, c, k)
            w = min(b, bps[j], t_next)
            if tp[turntable.TP_FREQ] != 0.0:  # a table ramp: RAMP_SPLIT pieces per sample (its 2 rad/s sinusoid)
                w = min(w, u + (b - times[i]) * (1.0 / RAMP_SPLIT))
            m = 0.5 * (u + w)
            ih = _advance(hp, ih, m)
            isp = _advance(sp, isp, m)
            if abs(lat - an[0]) > LAT_NEAR:
                an = _lat_anchor(lat, h0)
            dlat, dlon, d0, d1, d2, e0, e1, e2 = _gauss_piece(
                u, w, lat, an, tab, _piece(hp, ih), _piece(sp, isp), roll, pitch, heave, h0, level,
                taxes, tp)
            lat += dlat
            lon += dlon
            t0 += d0
            t1 += d1
            t2 += d2
            v0 += e0
            v1 += e1
            v2 += e2
            u = w
            if w == bps[j]:
                j += 1
            if w == t_next:
                c, k = turntable.next_piece(tlead, tpieces, c, k)
                t_next = turntable.piece_start(tlead, tpieces, tperiod, tstart, tlead_s, c, k + 1)
        if want_imu:
            dtheta[i, 0] = t0
            dtheta[i, 1] = t1
            dtheta[i, 2] = t2
            dv[i, 0] = v0
            dv[i, 1] = v1
            dv[i, 2] = v2
        if i >= first and (i - first) % out_every == 0:
            _record(truth, io, b, lat, lon, hp, _advance(hp, ih, b), sp, _advance(sp, isp, b),
                    roll, pitch, heave, h0, tab)
            io += 1
    state[0] = lat
    state[1] = lon
    state[2] = an[0]
