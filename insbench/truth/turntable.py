"""The IMU on a turntable between ship and sensors: the table's angles over time.

Frames: b the ship's body (forward, right, down), i the IMU.  A single-axis table turns
the IMU about the ship's down axis by the outer angle A; a dual-axis table then about
the outer frame's forward axis by the inner angle B:

    C_bi = Rz(A) Rx(B)        (IMU to ship; Rz(A) e.g. [[cA, -sA, 0], [sA, cA, 0], [0, 0, 1]])

so a vector in IMU axes x_i is C_bi x_i in ship axes.  The IMU's rate relative to the ship,
in IMU axes, is omega_bi_i = Rx(B)^T [0, 0, A_dot] + [B_dot, 0, 0].

A schedule is one table period of pieces on which each angle is linear in time (a dwell:
rate 0; a slew or a continuous rotation: constant rate), repeated for ever; the angles
after each period move on by the period's net rotation (a full turn for a continuous
rotation, zero for an alternating or indexing sequence that comes back).  The schedules
the field uses: ``continuous`` (one way, at a rate), ``alternating`` (forth and back
through an angle), ``indexed`` (stops at given positions with a dwell, slewing between
them at a rate; ``FOUR_POSITION`` single-axis, ``dual_axis_positions`` for 8 or 16
positions of a dual-axis table, or the user's own).  All inputs SI (rad, rad/s, s).

This module is the table's kinematics only: the covariance analysis resolves the sensor
errors through it (``estimation.errormodel.KinematicsStream``, ``table=``); a scenario's
``turntable:`` section builds one (``scenario.schema.TurntableSection``), started at the end
of the coarse alignment (stopped for levelling and gyrocompassing, turning through the fine
alignment and the navigation).  The truth's exact IMU increments
on a turning table and the Monte-Carlo are not here yet (issue 17).
"""

import dataclasses
from dataclasses import dataclass
import math

import numpy as np

#: a 4-position single-axis indexing sequence [rad]: 0, 180, 90, 270 deg (opposite pairs
#: first, so each pair's biases cancel within half a cycle)
FOUR_POSITION = tuple(math.radians(a) for a in (0.0, 180.0, 90.0, 270.0))


@dataclass(frozen=True)
class Schedule:
    """One period of a table schedule: piece k starts at t0[k] [s] with the angles
    angle0[k] (outer, inner) [rad] and turns at rate[k] (outer, inner) [rad/s];
    ``period`` [s]; after each period the angles move on by ``net`` (outer, inner) [rad].
    ``axes``: 1 (the outer axis only) or 2."""
    t0: np.ndarray
    angle0: np.ndarray
    rate: np.ndarray
    period: float
    net: np.ndarray
    axes: int = 1
    #: the time [s] the table starts turning (before: stopped at its zero position)
    start: float = 0.0

    def starting_at(self, start):
        """The same schedule started at ``start`` [s] (stopped at zero before it)."""
        return dataclasses.replace(self, start=float(start))

    def angles(self, t):
        """(A, B) [rad] and their rates (A_dot, B_dot) [rad/s] at the times t (any shape),
        each of shape t.shape + (2,)."""
        t = np.asarray(t, dtype=float) - self.start
        before = t < 0.0
        t = np.where(before, 0.0, t)
        cycles = np.floor(t / self.period)
        tau = t - cycles * self.period
        k = np.clip(np.searchsorted(self.t0, tau, side="right") - 1, 0, len(self.t0) - 1)
        rate = np.where(before[..., None], 0.0, self.rate[k])
        angle = self.angle0[k] + rate * (tau - self.t0[k])[..., None] + cycles[..., None] * self.net
        return np.where(before[..., None], 0.0, angle), rate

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

    def breakpoints(self, t_end):
        """The times in [0, t_end] at which a rate changes (piece starts), for the truth's
        quadrature to split its pieces at."""
        n = int(np.ceil(max(t_end - self.start, 0.0) / self.period)) + 1
        t = self.start + (self.t0[None, :] + self.period * np.arange(n)[:, None]).ravel()
        return t[(t > 0.0) & (t < t_end)]

    @property
    def peak_rate(self):
        """The fastest axis rate [rad/s]."""
        return float(np.max(np.abs(self.rate)))


def table_dcm(A, B):
    """C_bi = Rz(A) Rx(B) for arrays of outer and inner angles [rad]: shape + (3, 3)."""
    A, B = np.broadcast_arrays(np.asarray(A, float), np.asarray(B, float))
    cA, sA, cB, sB = np.cos(A), np.sin(A), np.cos(B), np.sin(B)
    C = np.zeros(A.shape + (3, 3))
    C[..., 0, 0], C[..., 0, 1], C[..., 0, 2] = cA, -sA * cB, sA * sB
    C[..., 1, 0], C[..., 1, 1], C[..., 1, 2] = sA, cA * cB, -cA * sB
    C[..., 2, 1], C[..., 2, 2] = sB, cB
    return C


def continuous(rate):
    """One-way rotation about the ship's down axis at ``rate`` [rad/s] (signed)."""
    if rate == 0.0:
        raise ValueError("a continuous rotation needs a rate")
    period = 2.0 * math.pi / abs(rate)
    return Schedule(t0=np.zeros(1), angle0=np.zeros((1, 2)), rate=np.array([[rate, 0.0]]),
                    period=period, net=np.array([math.copysign(2.0 * math.pi, rate), 0.0]))


def alternating(rate, angle=2.0 * math.pi):
    """Forth through ``angle`` [rad] at ``rate`` [rad/s], then back at the same rate: the
    scale factor's angle error of the forward leg undone by the return."""
    if rate <= 0.0 or angle <= 0.0:
        raise ValueError("an alternating rotation needs a positive rate and angle")
    leg = angle / rate
    return Schedule(t0=np.array([0.0, leg]), angle0=np.array([[0.0, 0.0], [angle, 0.0]]),
                    rate=np.array([[rate, 0.0], [-rate, 0.0]]), period=2.0 * leg, net=np.zeros(2))


def indexed(positions, dwell, slew_rate):
    """Stops at ``positions`` [rad] (single axis: angles; dual axis: (outer, inner) pairs),
    ``dwell`` [s] at each, slewing straight from one to the next (and from the last back to
    the first) with each axis at most at ``slew_rate`` [rad/s] (both axes finish together)."""
    p = np.asarray(positions, dtype=float)
    axes = 1 if p.ndim == 1 else 2
    p = np.column_stack([p, np.zeros(len(p))]) if axes == 1 else p
    if len(p) < 2 or dwell < 0.0 or slew_rate <= 0.0:
        raise ValueError("an indexing sequence needs two positions or more, a dwell >= 0 and a slew rate > 0")
    t0, angle0, rate = [], [], []
    t = 0.0
    for k in range(len(p)):
        a, b = p[k], p[(k + 1) % len(p)]
        if dwell > 0.0:
            t0.append(t), angle0.append(a), rate.append(np.zeros(2))
            t += dwell
        slew = float(np.max(np.abs(b - a))) / slew_rate
        if slew > 0.0:
            t0.append(t), angle0.append(a), rate.append((b - a) / slew)
            t += slew
    return Schedule(t0=np.array(t0), angle0=np.array(angle0), rate=np.array(rate), period=t,
                    net=np.zeros(2), axes=axes)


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
