"""The IMU on a turntable between ship and sensors: the table's angles over time.

Frames: b the ship's body (forward, right, down), i the IMU.  A single-axis table turns
the IMU about the ship's down axis by the outer angle A; a dual-axis table then about
the outer frame's forward axis by the inner angle B:

    C_bi = Rz(A) Rx(B)        (IMU to ship; Rz(A) e.g. [[cA, -sA, 0], [sA, cA, 0], [0, 0, 1]])

so a vector in IMU axes x_i is C_bi x_i in ship axes.  The IMU's rate relative to the ship,
in IMU axes, is omega_bi_i = Rx(B)^T [0, 0, A_dot] + [B_dot, 0, 0].

A schedule is a wait at zero until its start, an optional one-off lead (a spin-up), then
one table period of pieces repeated for ever, on each of which each angle is a line plus a
sinusoid in time (a dwell: rate 0; a coast or a continuous rotation: constant rate; a ramp:
the rate w (1 - cos(pi t / T)) / 2, its acceleration peaking at a given value and starting
and ending at zero); the angles after each period move on by the period's net rotation (a
full turn for a continuous rotation, zero for an alternating or indexing sequence that
comes back).  The schedules the field uses: ``continuous`` (one way, at a rate, spun up),
``alternating`` (forth and back through an angle), ``indexed`` (stops at given positions
with a dwell, slewing between them at a rate, a dual-axis table one axis at a time;
``FOUR_POSITION`` single-axis, ``dual_axis_positions`` for 8 or 16 positions, or the user's
own).  A rate step (infinite acceleration, the functions' default) suits the covariance
analysis' closed forms; the truth wants ramps (a scenario's default 10 deg/s^2): a step
costs the strapdown's coning and sculling algorithms a false velocity at every start and
stop, and two axes slewing together cone the IMU.  All inputs SI (rad, rad/s, rad/s^2, s).

This module is the table's kinematics: the truth's exact IMU increments turn through it
(``truth.trajectory``'s kernel, with the compiled piece lookup below: ``kernel_args``,
``locate``, ``piece_start``), the covariance analysis resolves the sensor errors through it
(``estimation.errormodel.KinematicsStream``, ``table=``), and the INS reads its angles back
through encoders (``Readout``) to report the ship's attitude.  A scenario's
``turntable:`` section builds one (``scenario.schema.TurntableSection``), started at the end
of the coarse alignment (stopped for levelling and gyrocompassing, turning through the fine
alignment and the navigation).
"""

import dataclasses
from dataclasses import dataclass
import math

import numpy as np
from numba import njit

#: a 4-position single-axis indexing sequence [rad]: 0, 180, 90, 270 deg (opposite pairs
#: first, so each pair's biases cancel within half a cycle)
FOUR_POSITION = tuple(math.radians(a) for a in (0.0, 180.0, 90.0, 270.0))


@dataclass(frozen=True)
class Pieces:
    """Pieces on which each angle (outer, inner) is a line plus a sinusoid in time: piece k
    starts at t0[k] [s] with the angles angle0[k] [rad], and from it

        angle = angle0 + rate tau + amp sin(freq tau),   rate = rate + amp freq cos(freq tau)

    (rate [rad/s], amp [rad] (n, 2); freq [rad/s] (n,); t0 (n,), t0[0] = 0).  The sinusoid
    shapes the table's rate ramps (``_ramp_rows``): a ramp from rest to a rate w over T is
    w (1 - cos(pi tau / T)) / 2, so the acceleration starts and ends at zero and the
    strapdown's two-sample coning and sculling algorithms see a smooth motion (a rate step
    or an acceleration step costs them a false velocity of 1e-5 or 1e-7 m/s at 100 Hz per
    event, tests/truth/test_turntable.py)."""
    t0: np.ndarray
    angle0: np.ndarray
    rate: np.ndarray
    amp: np.ndarray
    freq: np.ndarray

    def at(self, tau):
        """(angles, rates) at the times tau [s] from the first piece's start (tau >= 0; past
        the last start, on the last piece): each tau.shape + (2,)."""
        k = np.clip(np.searchsorted(self.t0, tau, side="right") - 1, 0, len(self.t0) - 1)
        d = (tau - self.t0[k])[..., None]
        w = self.freq[k][..., None]
        return (self.angle0[k] + d * self.rate[k] + self.amp[k] * np.sin(w * d),
                self.rate[k] + self.amp[k] * w * np.cos(w * d))

    def columns(self):
        """(n, 8) as the compiled truth takes them: ``P_T0 .. P_FREQ``."""
        return np.ascontiguousarray(np.column_stack([self.t0, self.angle0, self.rate, self.amp,
                                                     self.freq]), dtype=float)


def _pieces(rows):
    """Pieces from rows (t0, angle0 (2,), rate (2,), amp (2,), freq)."""
    if not rows:
        return None
    t0, a0, r, amp, w = zip(*rows)
    return Pieces(np.array(t0, float), np.array(a0, float).reshape(-1, 2),
                  np.array(r, float).reshape(-1, 2), np.array(amp, float).reshape(-1, 2),
                  np.array(w, float))


@dataclass(frozen=True)
class Schedule:
    """A table schedule: stopped at zero until ``start`` [s], then the one-off ``lead``
    pieces (a spin-up; None: none) for ``lead_s`` [s], then one period of ``pieces``
    (``period`` [s]) repeated for ever, the angles moving on by ``net`` (outer, inner) [rad]
    after each period.  ``axes``: 1 (the outer axis only) or 2."""
    pieces: Pieces
    period: float
    net: np.ndarray
    axes: int = 1
    start: float = 0.0
    lead: Pieces = None
    lead_s: float = 0.0

    def starting_at(self, start):
        """The same schedule started at ``start`` [s] (stopped at zero before it)."""
        return dataclasses.replace(self, start=float(start))

    def angles(self, t):
        """(A, B) [rad] and their rates (A_dot, B_dot) [rad/s] at the times t (any shape),
        each of shape t.shape + (2,)."""
        t = np.asarray(t, dtype=float) - self.start
        tp = np.maximum(t - self.lead_s, 0.0)
        cycles = np.floor(tp / self.period)
        angle, rate = self.pieces.at(tp - cycles * self.period)
        angle = angle + cycles[..., None] * self.net
        if self.lead is not None:
            in_lead = ((t >= 0.0) & (t < self.lead_s))[..., None]
            a_l, r_l = self.lead.at(np.clip(t, 0.0, self.lead_s))
            angle, rate = np.where(in_lead, a_l, angle), np.where(in_lead, r_l, rate)
        before = (t < 0.0)[..., None]
        return np.where(before, 0.0, angle), np.where(before, 0.0, rate)

    def C_bi(self, t):
        """IMU-to-ship rotation matrices at t: shape t.shape + (3, 3)."""
        return self.frame(t)[0]

    def omega_bi_i(self, t):
        """The IMU's angular rate relative to the ship, in IMU axes [rad/s]: t.shape + (3,)."""
        return self.frame(t)[1]

    def frame(self, t):
        """(C_bi (t.shape + (3, 3)), omega_bi_i [rad/s] (t.shape + (3,))) at t, the angles
        looked up once."""
        angle, rate = self.angles(t)
        B = angle[..., 1]
        omega = np.zeros(np.shape(B) + (3,))
        omega[..., 0] = rate[..., 1]
        omega[..., 1] = np.sin(B) * rate[..., 0]  # Rx(B)^T [0, 0, A_dot]
        omega[..., 2] = np.cos(B) * rate[..., 0]
        return table_dcm(angle[..., 0], B), omega

    def changes(self):
        """The times of one period, from its start, at which a rate or an acceleration
        changes (the pieces' starts)."""
        return self.pieces.t0

    @property
    def peak_rate(self):
        """The fastest axis rate [rad/s]."""
        return float(np.max(np.abs(self.pieces.rate)))


@dataclass(frozen=True)
class Readout:
    """How the INS reports its attitude on a table, and the encoders it reads the table with.

    ``ship``: the ship's attitude, C_bn = C_in C_bi(read)^T, the IMU's turned back by the
    angles the encoders read, A + dA, B + dB (``ship=False``: the IMU's own, C_in).  Each
    encoder has a bias (one draw per run) of ``bias_sigma`` and a white noise per reading of
    ``noise_sigma`` [rad]; a single-axis table has no inner encoder.  To first order the
    ship's attitude error is the IMU's plus the readout's (derived in ``phi_readout``)."""
    ship: bool = True
    bias_sigma: float = 0.0
    noise_sigma: float = 0.0

    def read(self, table, t, rng):
        """The angles (A, B) [rad] (m, 2) one run's encoders read at the times t (m,): true
        plus the run's bias (its first two draws) and a noise per reading (rng: the run's
        encoder stream)."""
        angle = table.angles(t)[0]
        bias = self.bias_sigma * rng.standard_normal(2)
        noise = self.noise_sigma * rng.standard_normal(angle.shape)
        err = bias + noise
        if table.axes == 1:
            err[:, 1] = 0.0
        return angle + err

    def variance(self, axes):
        """The readout errors' variances (dA, dB) [rad^2]: bias and noise (the inner none on a
        single-axis table)."""
        v = self.bias_sigma ** 2 + self.noise_sigma ** 2
        return np.array([v, v if axes == 2 else 0.0])


def phi_readout(C_bn, A, dA, dB):
    """The ship attitude error [rad] (..., 3) in n that readout errors dA, dB [rad] of the
    table angles add, to first order: with C_bi(read) = C_bi (I + [eps x]), eps = Rx(B)^T e_z dA
    + e_x dB in IMU axes, C_bn(reported) = (I - [phi x]) C_in (I - [eps x]) C_bi^T gives
    phi_ship = phi_imu + C_in eps = phi_imu + C_bn (e_z dA + Rz(A) e_x dB)."""
    A = np.asarray(A, float)
    v = np.stack([np.cos(A) * dB, np.sin(A) * dB, dA * np.ones_like(A)], axis=-1)
    return np.einsum("...ij,...j->...i", C_bn, v)


def ship_attitude_variance(C_bn, A, var):
    """diag of the readout's covariance in n, (..., 3) [rad^2]: C_bn M diag(var) M^T C_bn^T with
    M = [e_z, Rz(A) e_x], ``phi_readout``'s columns, var (2,) = (var dA, var dB)."""
    return (var[0] * phi_readout(C_bn, A, 1.0, 0.0) ** 2
            + var[1] * phi_readout(C_bn, A, 0.0, 1.0) ** 2)


def table_dcm(A, B):
    """C_bi = Rz(A) Rx(B) for arrays of outer and inner angles [rad]: shape + (3, 3)."""
    A, B = np.broadcast_arrays(np.asarray(A, float), np.asarray(B, float))
    cA, sA, cB, sB = np.cos(A), np.sin(A), np.cos(B), np.sin(B)
    C = np.zeros(A.shape + (3, 3))
    C[..., 0, 0], C[..., 0, 1], C[..., 0, 2] = cA, -sA * cB, sA * sB
    C[..., 1, 0], C[..., 1, 1], C[..., 1, 2] = sA, cA * cB, -cA * sB
    C[..., 2, 1], C[..., 2, 2] = sB, cB
    return C


def _ramp_time(rate, accel):
    """Duration [s] of a ramp from rest to ``rate`` whose acceleration peaks at ``accel``:
    w (1 - cos(pi tau / T)) / 2 peaks at w pi / (2 T) (0 if accel is infinite: a rate step)."""
    return 0.0 if math.isinf(accel) else 0.5 * math.pi * abs(rate) / accel


def _ramp_rows(t, a, rate, T, up):
    """The row of a ramp from rest (up) or to rest (not up) over T [s], starting at t with the
    angles a (2,), to or from the rates ``rate`` (2,): the angle moves by rate T / 2."""
    w = math.pi / T
    return (t, a, 0.5 * rate, (-0.5 if up else 0.5) * rate / w, w)


def _zero():
    return np.zeros(2)


def continuous(rate, accel=math.inf):
    """One-way rotation about the ship's down axis at ``rate`` [rad/s] (signed), spun up
    from rest with the acceleration peaking at ``accel`` [rad/s^2] (infinite: a rate step)."""
    if rate == 0.0:
        raise ValueError("a continuous rotation needs a rate")
    if not accel > 0.0:
        raise ValueError("a table's angular acceleration must be > 0")
    period = 2.0 * math.pi / abs(rate)
    T = _ramp_time(rate, accel)
    r = np.array([rate, 0.0])
    lead = _pieces([_ramp_rows(0.0, _zero(), r, T, True)]) if T else None
    return Schedule(pieces=_pieces([(0.0, 0.5 * T * r, r, _zero(), 0.0)]), period=period,
                    net=np.array([math.copysign(2.0 * math.pi, rate), 0.0]), lead=lead, lead_s=T)


def alternating(rate, angle=2.0 * math.pi, accel=math.inf):
    """Forth through ``angle`` [rad] at ``rate`` [rad/s], then back at the same rate: the
    scale factor's angle error of the forward leg undone by the return.  Each leg starts
    and ends at rest, ramping with the acceleration peaking at ``accel`` [rad/s^2]
    (infinite: rate steps, the rate then reversing at once); the same as
    ``indexed((0, angle), 0, rate, accel)``."""
    if rate <= 0.0 or angle <= 0.0:
        raise ValueError("an alternating rotation needs a positive rate and angle")
    return indexed((0.0, angle), 0.0, rate, accel)


def _slew_rows(t, a, b, slew_rate, accel):
    """Rows of a slew from rest at a to rest at b (outer, inner) [rad]: the axis with the
    longer way at most at ``slew_rate``, its acceleration peaking at ``accel`` (ramps up,
    a coast, ramps down; two ramps alone if the way is too short to reach the rate; rate
    steps if accel is infinite), the other axis on the same profile scaled, so both finish
    together.  Returns (rows, duration)."""
    d = b - a
    big = float(np.max(np.abs(d)))
    if big == 0.0:
        return [], 0.0
    u = d / big  # each axis' share of the longer way
    peak = slew_rate
    T = _ramp_time(peak, accel)
    if peak * T > big:  # never at the rate: two ramps, each covering peak T / 2 = big / 2
        peak = math.sqrt(2.0 * accel * big / math.pi)
        T = _ramp_time(peak, accel)
    coast = (big - peak * T) / peak
    rows = []
    if T:
        rows.append(_ramp_rows(t, a, u * peak, T, True))
    if coast > 0.0:
        rows.append((t + T, a + u * (0.5 * peak * T), u * peak, _zero(), 0.0))
    else:
        coast = 0.0
    if T:
        rows.append(_ramp_rows(t + T + coast, a + u * (big - 0.5 * peak * T), u * peak, T, False))
    return rows, 2.0 * T + coast


def indexed(positions, dwell, slew_rate, accel=math.inf):
    """Stops at ``positions`` [rad] (single axis: angles; dual axis: (outer, inner) pairs),
    ``dwell`` [s] at each, slewing straight from one to the next (and from the last back to
    the first) with each axis at most at ``slew_rate`` [rad/s], the acceleration peaking at
    ``accel`` [rad/s^2] (both axes finish together; infinite accel: rate steps)."""
    p = np.asarray(positions, dtype=float)
    axes = 1 if p.ndim == 1 else 2
    p = np.column_stack([p, np.zeros(len(p))]) if axes == 1 else p
    if len(p) < 2 or dwell < 0.0 or slew_rate <= 0.0 or not accel > 0.0:
        raise ValueError("an indexing sequence needs two positions or more, a dwell >= 0, a slew "
                         "rate > 0 and an angular acceleration > 0")
    rows = []
    t = 0.0
    for k in range(len(p)):
        a, b = p[k], p[(k + 1) % len(p)]
        if dwell > 0.0:
            rows.append((t, a, _zero(), _zero(), 0.0))
            t += dwell
        for via in ((np.array([b[0], a[1]]), b) if axes == 2 else (b,)):  # one axis at a time
            slew, duration = _slew_rows(t, a, via, slew_rate, accel)
            rows += slew
            t += duration
            a = via
    return Schedule(pieces=_pieces(rows), period=t, net=np.zeros(2), axes=axes)


def dual_axis_positions(n=16):
    """Positions (outer, inner) [rad] of a dual-axis indexing sequence: n = 8, the outer
    axis through 0, 180, 90, 270 deg with the inner axis at 0 and then at 180 deg; n = 16,
    the same with the inner axis also at 90 and 270 deg.  The IMU's x axis (the inner axis)
    stays level and turns with the outer angle; its y and z axes are turned by the inner
    one, so the z axis spends as long up as down: every axis' bias averages out over the
    sequence (the single axis leaves the z bias alone)."""
    outer = FOUR_POSITION
    inner = {8: (0.0, math.pi), 16: (0.0, math.pi, 0.5 * math.pi, 1.5 * math.pi)}
    if n not in inner:
        raise ValueError("dual-axis sequences of 8 or 16 positions")
    return tuple((a, b) for b in inner[n] for a in outer)


# ---------------------------------------------------------------- the compiled lookup
#: columns of the pieces arrays the compiled kernels take (``Pieces.columns``)
P_T0, P_A0, P_B0, P_ADOT, P_BDOT, P_AAMP, P_BAMP, P_FREQ = range(8)
N_P = 8
#: slots of the tuple ``piece`` returns: the piece's start [s], the angles there [rad], the
#: lines' rates [rad/s], the sinusoids' amplitudes [rad] and their frequency [rad/s]
TP_START, TP_A, TP_B, TP_ADOT, TP_BDOT, TP_AAMP, TP_BAMP, TP_FREQ = range(8)
#: ``kernel_args`` of no table: never starts turning (``axes`` 0 skips the table stage)
NO_TABLE_AXES = 0
#: the compiled lookup's cycles: -2 stopped before the start, -1 the lead (spin-up), then
#: the periods 0, 1, ...
STOPPED, LEAD = -2, -1


def kernel_args(schedule):
    """(lead (m, N_P), pieces (n, N_P), period [s], start [s], lead_s [s], net (2,) [rad], axes)
    as the compiled truth takes a schedule (no lead: m = 0); None: no table (axes 0).  The
    net rotation is taken modulo a full turn (a continuous rotation's 2 pi: zero), which
    leaves every rotation matrix as it is and keeps the angles small."""
    if schedule is None:
        return np.zeros((0, N_P)), np.zeros((1, N_P)), 1.0, np.inf, 0.0, np.zeros(2), NO_TABLE_AXES
    lead = np.zeros((0, N_P)) if schedule.lead is None else schedule.lead.columns()
    net = np.array([math.remainder(float(x), 2.0 * math.pi) for x in schedule.net])
    return (lead, schedule.pieces.columns(), float(schedule.period), float(schedule.start),
            float(schedule.lead_s), net, int(schedule.axes))


@njit(cache=True, inline="always")
def piece_start(lead, pieces, period, start, lead_s, c, k):
    """Start [s] of piece k of cycle c (k past the cycle's last piece: the next cycle's
    start, the same number as its piece 0).  Cycle STOPPED ends at ``start``, LEAD runs the
    lead's pieces from it, the periods follow from ``start + lead_s``.  One formula for every
    start, so that locating a time and stepping from piece to piece agree to the bit (chunk
    invariance)."""
    if c == STOPPED:
        return -np.inf if k == 0 else start
    if c == LEAD:
        return start + lead[k, P_T0] if k < lead.shape[0] else start + lead_s
    if k >= pieces.shape[0]:
        return start + lead_s + (c + 1) * period
    return start + lead_s + c * period + pieces[k, P_T0]


@njit(cache=True, inline="always")
def next_piece(lead, pieces, c, k):
    """The piece after (c, k) (the lead skipped when there is none)."""
    if c == STOPPED:
        return (LEAD, 0) if lead.shape[0] > 0 else (0, 0)
    if c == LEAD:
        return (LEAD, k + 1) if k + 1 < lead.shape[0] else (0, 0)
    if k + 1 >= pieces.shape[0]:
        return c + 1, 0
    return c, k + 1


@njit(cache=True, inline="always")
def locate(lead, pieces, period, start, lead_s, u):
    """(c, k): the piece holding the time u, piece_start(c, k) <= u < the next one's start."""
    if u < start:
        return STOPPED, 0
    if u < start + lead_s:
        k = 0
        while k + 1 < lead.shape[0] and piece_start(lead, pieces, period, start, lead_s, LEAD, k + 1) <= u:
            k += 1
        return LEAD, k
    c = int(np.floor((u - start - lead_s) / period))
    while c > 0 and piece_start(lead, pieces, period, start, lead_s, c, 0) > u:
        c -= 1
    while piece_start(lead, pieces, period, start, lead_s, c + 1, 0) <= u:
        c += 1
    k = 0
    while k + 1 < pieces.shape[0] and piece_start(lead, pieces, period, start, lead_s, c, k + 1) <= u:
        k += 1
    return c, k


@njit(cache=True, inline="always")
def piece(lead, pieces, period, start, lead_s, net, c, k):
    """Piece (c, k) as (t_b, A(t_b), B(t_b), A_dot, B_dot, A_amp, B_amp, freq): its start [s],
    and from it the angles' lines and sinusoids (``Pieces``); STOPPED: all zero."""
    if c == STOPPED:
        return (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    tb = piece_start(lead, pieces, period, start, lead_s, c, k)
    if c == LEAD:
        return (tb, lead[k, P_A0], lead[k, P_B0], lead[k, P_ADOT], lead[k, P_BDOT],
                lead[k, P_AAMP], lead[k, P_BAMP], lead[k, P_FREQ])
    return (tb, pieces[k, P_A0] + c * net[0], pieces[k, P_B0] + c * net[1], pieces[k, P_ADOT],
            pieces[k, P_BDOT], pieces[k, P_AAMP], pieces[k, P_BAMP], pieces[k, P_FREQ])
