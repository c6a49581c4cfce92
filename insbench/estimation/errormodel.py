"""Linearised error dynamics of the NED strapdown mechanization along a true trajectory.

Formulation (Titterton & Weston 2004, sec. 12.3; Groves 2013, sec. 14.2.4, with
Titterton's sign for the attitude error).  Every error is *computed minus true*:

* position ``dlat``, ``dlon`` [rad], ``dh`` [m] (height up);
* velocity ``dv_N``, ``dv_E``, ``dv_D`` [m/s];
* attitude: the phi-angle of ``insbench.attitude``, C_bn_computed = (I - [phi x]) C_bn_true,
  ``phi_N``, ``phi_E``, ``phi_D`` [rad], resolved in n.

With the sensor errors d_omega_ib (gyro) and d_f_b (accelerometer), both measured minus true
in the body frame,

    phi'   = -omega_in x phi + d_omega_in - C_bn d_omega_ib
    dv'    =  f_n x phi + C_bn d_f_b - (2 omega_ie + omega_en) x dv
              - (2 d_omega_ie + d_omega_en) x v + d_g
    dlat'  =  dv_N / (R_N + h) - v_N dh / (R_N + h)^2
    dlon'  =  dv_E / ((R_E + h) cos L) + v_E tan L dlat / ((R_E + h) cos L)
              - v_E dh / ((R_E + h)^2 cos L)
    dh'    = -dv_D

with d_omega_ie = Omega (-sin L, 0, -cos L) dlat, d_omega_en the perturbation of the
transport rate in dlat, dh and dv, and d_g = (0, 0, -2 g dh / R) (the small
latitude dependence of gravity and of the radii is neglected, as in Groves).  The
vertical channel follows the integrator's mode: held (dh = dv_D = 0, rows zeroed),
damped (the loop gains of ``insbench.ins.strapdown``) or free.

Sensor errors are augmented states, one block per term of the IMU spec that is
non-zero (``sensors.imu_errors``'s model: d_x = (S + M) x + b + m + noise):

========  ====  ==================================================  ===========
block     size  meaning                                             dynamics
========  ====  ==================================================  ===========
``b_g``   3     gyro random-constant bias [rad/s]                   constant
``gm_g``  3     gyro Gauss-Markov bias [rad/s]                      -1/tau
``sf_g``  3     gyro scale-factor errors [-]                        constant
``ma_g``  6     gyro misalignments, K_ij for (i, j) in ``OFFDIAG``  constant
``b_a`` ... ``ma_a``  the same for the accelerometers [m/s^2]
========  ====  ==================================================  ===========

Process noise: angle random walk N_g (two-sided PSD N_g^2 [rad^2/s]) enters phi
through -C_bn, velocity random walk N_a through C_bn, and each Gauss-Markov state is
driven with PSD 2 sigma^2 / tau.  A white noise resolved through a frame that turns within
a step has the step mean of C_bn diag(N^2) C_bn^T as its PSD, which is not
C_bar diag(N^2) C_bar^T of the mean attitude C_bar: the mean of rotation matrices shrinks
when the frame turns (across the turn's axis to sin(a/2)/(a/2) of a turn by a: 0.13 % off
at 10 deg, 4.5 % at 60 deg, nothing left of it after a full turn), the mean of the outer
products does not (the PSD stays N^2 I when the three axes' noise is equal).
``Kinematics.C2_bn`` carries that second moment, for the IMU on a turntable and for a
turning or rolling ship alike.  Quantisation noise (bounded angle error, carried residual)
is not modelled.

Along a trajectory the system matrix is time-varying.  ``KinematicsStream`` samples the
trajectory at a sub-step and returns, per covariance step, the time averages of the
quantities F depends on (including C_bn omega_ib^T and C_bn f_b^T, so a scale-factor
error during a fast turn is weighted by the angle actually turned), so F of a step is
the exact mean of F(t) over it.
"""

from dataclasses import dataclass

import numpy as np
from numba import njit

from insbench import earth
from insbench.earth import OMEGA_IE
from insbench.ins import strapdown
from insbench.sensors.imu_errors import OFFDIAG, ImuSpec
from insbench.timing import whole
from insbench.truth import gravity, trajectory as truth_cols
from insbench.truth.ideal_imu import TruthStream

NAV_STATES = ("dlat", "dlon", "dh", "dv_N", "dv_E", "dv_D", "phi_N", "phi_E", "phi_D")
DLAT, DLON, DH, DVN, DVE, DVD, PHIN, PHIE, PHID = range(9)
N_NAV = 9
POS, VEL, ATT = slice(0, 3), slice(3, 6), slice(6, 9)
#: the navigation errors a filter is judged on (``analysis.consistency``): the horizontal
#: position and velocity and the attitude (the vertical channel is held or damped to a
#: reference, not estimated), in this order
JUDGED = (DLAT, DLON, DVN, DVE, PHIN, PHIE, PHID)
#: the judged navigation errors' sub-states, each judged on its own too (NEES per sub-state)
JUDGED_SUB_STATES = (("position", (DLAT, DLON)), ("velocity", (DVN, DVE)),
                     ("attitude", (PHIN, PHIE, PHID)))
#: the sensor blocks judged beside them, where a filter estimates them: the constant biases
JUDGED_BLOCKS = ("b_g", "b_a")


# --- the navigation errors' Jacobians, for the measurement models (compiled) -----------
# A measurement of the INS's position or velocity is z = f(INS) - aid = H x + noise; the
# error model gives the rows of H of each kind of quantity (the measurement code computes
# z and names no state), in the error convention above (computed minus true, the phi-angle:
# C_INS = (I - [phi x]) C, so C_INS a = C a + (C a) x phi).

@njit(cache=True, nogil=True, inline="always")
def skew_into(H, row, col, a):
    """H[row:row+3, col:col+3] <- skew(a) (a x b = skew(a) b)."""
    H[row, col + 1], H[row, col + 2] = -a[2], a[1]
    H[row + 1, col], H[row + 1, col + 2] = a[2], -a[0]
    H[row + 2, col], H[row + 2, col + 1] = -a[1], a[0]


@njit(cache=True, nogil=True, inline="always")
def position_jacobian_into(H, row, m_lat, m_lon, arm_n):
    """H[row:row+3] <- the Jacobian of the north, east, down position [m] of a point at
    ``arm_n`` = C_bn l_b from the INS: m_lat = R_N + h and m_lon = (R_E + h) cos lat [m/rad]
    on dlat, dlon, -1 on dh (up), skew(arm_n) on phi."""
    H[row, DLAT] = m_lat
    H[row + 1, DLON] = m_lon
    H[row + 2, DH] = -1.0
    skew_into(H, row, PHIN, arm_n)


@njit(cache=True, nogil=True, inline="always")
def ned_velocity_jacobian_into(H, row, arm_v):
    """H[row:row+3] <- the Jacobian of the NED velocity [m/s] of a point moving with the
    body at arm_v = C_bn (omega_eb x l_b) from the INS: I on dv, skew(arm_v) on phi."""
    for i in range(3):
        H[row + i, DVN + i] = 1.0
    skew_into(H, row, PHIN, arm_v)


@njit(cache=True, nogil=True, inline="always")
def body_velocity_jacobian_into(H, row, C, Sv, axes):
    """H[row:row+axes] <- the Jacobian of the first ``axes`` body-frame components of the
    velocity C_bn^T v: C_INS^T v = C^T (I + [phi x]) v = C^T v - C^T [v x] phi, so C^T on dv
    and -C^T [v x] on phi (C (3, 3) C_bn, Sv (3, 3) skew(v_n))."""
    for i in range(axes):
        for c in range(3):
            H[row + i, DVN + c] = C[c, i]
            H[row + i, PHIN + c] = -(C[0, i] * Sv[0, c] + C[1, i] * Sv[1, c] + C[2, i] * Sv[2, c])


def judged_states(layout):
    """(k,) int: the states of ``layout`` a consistency check judges, ``JUDGED`` then the
    slots of the ``JUDGED_BLOCKS`` it has."""
    extra = [i for b in JUDGED_BLOCKS if b in layout for i in range(layout[b].start, layout[b].stop)]
    return np.array(list(JUDGED) + extra, dtype=np.int64)

#: sensor blocks in state order: name -> (size, attribute of SensorSpec, triad)
SENSOR_BLOCKS = (
    ("b_g", 3, "bias", "gyro"), ("gm_g", 3, "gm_sigma", "gyro"),
    ("sf_g", 3, "scale_factor", "gyro"), ("ma_g", 6, "misalignment", "gyro"),
    ("b_a", 3, "bias", "accel"), ("gm_a", 3, "gm_sigma", "accel"),
    ("sf_a", 3, "scale_factor", "accel"), ("ma_a", 6, "misalignment", "accel"),
)
_AXES = "xyz"
#: the gravity field's blocks (``truth.gravity``): per NED component of a Gauss-Markov field
#: its ``gravity.ORDER`` states (value, scaled slope and curvature in distance) [m/s^2], and
#: one unit-amplitude state of the deterministic residual (a constant or a grid left in, a
#: compensation grid): the truth's, never a filter's
GRAVITY_BLOCKS = ("grav_N", "grav_E", "grav_D")
GRAVITY_FIELD = "grav_det"
#: the blocks of the truth alone: a filter's layout never has them (``alignment.filter_layout``)
TRUTH_ONLY_BLOCKS = GRAVITY_BLOCKS + (GRAVITY_FIELD,)


def _sigmas(spec: ImuSpec, attr, triad):
    """The per-axis sigmas (size,) of one sensor block (held per axis by ``SensorSpec``)."""
    return getattr(getattr(spec, triad), attr)


@dataclass(frozen=True)
class StateLayout:
    """Which error states exist and where: the 9 navigation states, then sensor blocks.

    ``layout["b_g"]`` is the slice of a block; ``layout.names`` the state names.
    """
    blocks: tuple  # ((name, start, size), ...) for the sensor blocks present
    n: int

    @classmethod
    def from_spec(cls, spec: ImuSpec, blocks=None):
        """Include each sensor block whose sigma is non-zero in ``spec`` (or the named ``blocks``)."""
        out, start = [], N_NAV
        for name, size, attr, triad in SENSOR_BLOCKS:
            wanted = np.any(_sigmas(spec, attr, triad)) if blocks is None else name in blocks
            if wanted:
                out.append((name, start, size))
                start += size
        g = spec.gravity
        for c, name in enumerate(GRAVITY_BLOCKS):
            if g.has_random and g.random.sigma[c] != 0.0 if blocks is None else name in blocks:
                out.append((name, start, gravity.ORDER))
                start += gravity.ORDER
        if g.has_deterministic if blocks is None else GRAVITY_FIELD in blocks:
            out.append((GRAVITY_FIELD, start, 1))
            start += 1
        return cls(tuple(out), start)

    def __contains__(self, name):
        return any(b[0] == name for b in self.blocks)

    def __getitem__(self, name):
        for b, start, size in self.blocks:
            if b == name:
                return slice(start, start + size)
        raise KeyError(f"no error state block {name!r} in this layout")

    @property
    def names(self):
        names = list(NAV_STATES)
        for b, _, size in self.blocks:
            if b in TRUTH_ONLY_BLOCKS:
                names += [b] if size == 1 else [f"{b}_{k}" for k in range(size)]
            elif size == 3:
                names += [f"{b}_{a}" for a in _AXES]
            else:
                names += [f"{b}_{_AXES[i]}{_AXES[j]}" for i, j in OFFDIAG]
        return names

    @property
    def driven(self):
        """Indices of the states white noise can reach: navigation and Gauss-Markov states.

        The other sensor states are constants: nothing drives them and nothing but
        themselves acts on them, so the discrete process noise lives in this block.
        """
        idx = list(range(N_NAV))
        for name in ("gm_g", "gm_a") + GRAVITY_BLOCKS:
            if name in self:
                idx += list(range(self[name].start, self[name].stop))
        return np.array(idx)

    def sensor_sigma(self, spec: ImuSpec):
        """Standard deviation of every sensor state from the spec (zero for the navigation
        and the gravity states: ``gravity_covariance``)."""
        sigma = np.zeros(self.n)
        for name, size, attr, triad in SENSOR_BLOCKS:
            if name in self:
                sigma[self[name]] = _sigmas(spec, attr, triad)
        return sigma

    def gravity_covariance(self, spec: ImuSpec):
        """(n, n): the gravity states' covariance where the track starts: each Gauss-Markov
        component's stationary covariance (sigma^2 times ``unit_stationary``, scaled by the
        residual fraction squared), and a unit variance of the deterministic residual's
        amplitude (its coupling carries the residual itself: ``system_matrices``)."""
        P = np.zeros((self.n, self.n))
        g = spec.gravity
        for c, name in enumerate(GRAVITY_BLOCKS):
            if name in self and g.random is not None:
                s = self[name]
                P[s, s] = (g.fraction * g.random.sigma[c]) ** 2 * g.random.unit_stationary()
        if GRAVITY_FIELD in self and g.has_deterministic:
            P[self[GRAVITY_FIELD], self[GRAVITY_FIELD]] = 1.0
        return P

    def gravity_outputs(self):
        """(3, n): the residual disturbance delta_g_n of the Gauss-Markov states (their
        value states; the deterministic part is ``Kinematics.dg_n`` times its amplitude)."""
        T = np.zeros((3, self.n))
        for c, name in enumerate(GRAVITY_BLOCKS):
            if name in self:
                T[c, self[name].start] = 1.0
        return T


@dataclass
class Kinematics:
    """Step-averaged quantities F depends on, per covariance step k (arrays over k).

    lat, h [rad, m]; v_n (N, 3) [m/s]; C_bn (N, 3, 3); f_n (N, 3) [m/s^2];
    W_g[k, :, i, j] = mean of C_bn[:, i] omega_ib_b[j]; W_a the same with f_b;
    C2_bn[k, j] (N, 3, 3, 3): the mean over the step of c_j c_j^T, c_j = C_bn[:, j] the body
    axis j resolved in n (the PSD of a white noise on that axis, ``process_noise``);
    speed (N,) [m/s] the mean speed over ground (the gravity field's distance per second);
    dg_n (N, 3) [m/s^2] the mean deterministic gravity residual (``truth.gravity``).
    """
    t0: np.ndarray
    step: float
    lat: np.ndarray
    h: np.ndarray
    v_n: np.ndarray
    C_bn: np.ndarray
    f_n: np.ndarray
    W_g: np.ndarray
    W_a: np.ndarray
    C2_bn: np.ndarray
    speed: np.ndarray
    dg_n: np.ndarray

    def __len__(self):
        return self.lat.shape[0]

    _FIELDS = ("lat", "h", "v_n", "C_bn", "f_n", "W_g", "W_a", "C2_bn", "speed", "dg_n")

    def distinct(self, rtol=1e-12):
        """(first, index): steps that start a run of unchanged kinematics, and each step's run.

        A step joins the current run if every field differs from the run's first step
        by at most ``rtol`` times the field's largest magnitude in the chunk (a
        stationary leg differs only by rounding, about 1e-16), so such steps share F,
        Q and one discretisation.
        """
        N = len(self)
        x = np.concatenate([getattr(self, f).reshape(N, -1) for f in self._FIELDS], axis=1)
        tol = np.concatenate([np.full(getattr(self, f).reshape(N, -1).shape[1],
                                      rtol * np.abs(getattr(self, f)).max())
                              for f in self._FIELDS])
        index = _runs(x, tol)
        return np.flatnonzero(np.diff(index, prepend=-1)), index

    def take(self, steps):
        """The kinematics of the given steps only."""
        return Kinematics(t0=self.t0[steps], step=self.step,
                          **{name: getattr(self, name)[steps] for name in self._FIELDS})


class KinematicsStream:
    """Step-averaged truth (:class:`Kinematics`) for consecutive covariance steps of ``step`` [s].

    The trajectory is sampled with exact increments every ``sub_dt`` (rounded so a
    whole number fits in a step), starting at ``t_start``; the attitude of a
    sub-sample is taken at its midpoint, C_bn(end) (I - [dtheta/2 x]) + [omega_in dt/2 x] C_bn(end)
    (the body turns by dtheta against inertial space, the navigation frame by omega_in dt).

    ``table`` (a ``truth.turntable.Schedule``): the IMU turns on a table, so the sensor
    errors are the IMU frame's.  C_bn, W_g and W_a are then those of the IMU, at each
    sub-sample's midpoint: C_in = C_bn C_bi, omega_ib_i = C_bi^T omega_ib_b + omega_bi_i,
    f_i = C_bi^T f_b, with C_bi taken at the midpoint (an error of (turn per sub-sample)^2 / 24
    relative, 1.5e-4 at 6 deg per sub-sample).  The table's time is the trajectory's.

    ``gravity`` (a ``truth.gravity.GravityField``): its deterministic residual is averaged
    over each step at the sub-samples' positions (``Kinematics.dg_n``).
    """

    def __init__(self, trajectory, step, t_start=0.0, sub_dt=0.1, table=None, gravity_field=None):
        self.table = table
        self.gravity = gravity_field if gravity_field is not None and gravity_field.has_deterministic else None
        self.step = float(step)
        self.m = max(1, int(np.ceil(step / sub_dt - 1e-9)))
        self.sub = self.step / self.m
        k0 = whole(t_start, self.sub, "t_start", f"sub-steps of {self.sub:g} s", zero=True)
        self.t = float(t_start)
        self._stream = TruthStream(trajectory, self.sub)
        while k0:  # skip to the start, in bounded pieces
            k0 -= len(self._stream.next(min(k0, 1_000_000))[0])

    def next(self, n_steps):
        m, sub = self.m, self.sub
        dtheta, dv, truth = self._stream.next(n_steps * m)
        C_end = truth_cols.Trajectory.records_dcm(truth)
        w_in = earth.omega_ie_n(truth[:, truth_cols.LAT]) + earth.omega_en_n(
            truth[:, truth_cols.LAT], truth[:, truth_cols.H], truth[:, truth_cols.VEL])
        if self.table is not None:  # the IMU's frame: C_in = C_bn C_bi, rates and forces in i
            mid = self.t + sub * (np.arange(n_steps * m) + 0.5)
            C_bi, omega_bi_i = self.table.frame(mid)
        else:
            C_bi, omega_bi_i = np.empty((0, 3, 3)), np.empty((0, 3))
        C, f_n, W_g, W_a, C2 = (np.empty((n_steps, 3, 3)), np.empty((n_steps, 3)),
                                np.empty((n_steps, 3, 3, 3)), np.empty((n_steps, 3, 3, 3)),
                                np.empty((n_steps, 3, 3, 3)))
        _step_means(np.ascontiguousarray(C_end), np.ascontiguousarray(w_in), np.ascontiguousarray(dtheta),
                    np.ascontiguousarray(dv), sub, m,
                    np.ascontiguousarray(C_bi), np.ascontiguousarray(omega_bi_i), C, f_n, W_g, W_a, C2)

        def mean(x):
            return x.reshape((n_steps, m) + x.shape[1:]).mean(axis=1)

        kin = Kinematics(
            t0=self.t + self.step * np.arange(n_steps), step=self.step,
            lat=mean(truth[:, truth_cols.LAT]), h=mean(truth[:, truth_cols.H]), v_n=mean(truth[:, truth_cols.VEL]),
            C_bn=C, f_n=f_n, W_g=W_g, W_a=W_a, C2_bn=C2,
            speed=mean(np.hypot(truth[:, truth_cols.VN], truth[:, truth_cols.VE])),
            dg_n=(np.zeros((n_steps, 3)) if self.gravity is None else
                  mean(self.gravity.deterministic(truth[:, truth_cols.LAT], truth[:, truth_cols.LON]))),
        )
        self.t += n_steps * self.step
        return kin


@njit(cache=True, nogil=True)
def _step_means(C_end, w_in, dtheta, dv, sub, m, C_bi, omega_bi_i, C_bn, f_n, W_g, W_a, C2_bn):
    """The step means of ``Kinematics``'s attitude terms over m sub-samples a step, in one pass.

    Per sub-sample k (``KinematicsStream``): the midpoint attitude
    C = C_end (I - [dtheta/2 x]) + [w_in sub/2 x] C_end (C_end (N, 3, 3) at its end, w_in (N, 3)
    the navigation frame's rate [rad/s]), the rate w = dtheta / sub and the specific force
    f = dv / sub [rad/s, m/s^2] (dtheta, dv (N, 3)); on a turntable (C_bi (N, 3, 3),
    omega_bi_i (N, 3); empty without one) those of the IMU's frame, C C_bi, C_bi^T w +
    omega_bi_i and C_bi^T f.  Written, per step (n = N / m): C_bn (n, 3, 3) the mean of C, f_n
    (n, 3) of C f, W_g and W_a (n, 3, 3, 3) of C_ij w_l and C_ij f_l, C2_bn (n, 3, 3, 3) of
    C_ij C_lj indexed [j, i, l] (``axis_moments``); each sum over the step taken in order,
    then divided by m."""
    n = C_bn.shape[0]
    table = C_bi.shape[0] > 0
    A = np.empty((3, 3))
    Cm = np.empty((3, 3))
    w = np.empty(3)
    f = np.empty(3)
    for s in range(n):
        C_bn[s] = 0.0
        f_n[s] = 0.0
        W_g[s] = 0.0
        W_a[s] = 0.0
        C2_bn[s] = 0.0
        for j in range(m):
            k = s * m + j
            h0, h1, h2 = 0.5 * dtheta[k, 0], 0.5 * dtheta[k, 1], 0.5 * dtheta[k, 2]
            z0, z1, z2 = 0.5 * sub * w_in[k, 0], 0.5 * sub * w_in[k, 1], 0.5 * sub * w_in[k, 2]
            for i in range(3):  # C_end - C_end [h x] + [z x] C_end
                c0, c1, c2 = C_end[k, i, 0], C_end[k, i, 1], C_end[k, i, 2]
                A[i, 0] = c0 - (c1 * h2 - c2 * h1)
                A[i, 1] = c1 - (c2 * h0 - c0 * h2)
                A[i, 2] = c2 - (c0 * h1 - c1 * h0)
            for l in range(3):
                e0, e1, e2 = C_end[k, 0, l], C_end[k, 1, l], C_end[k, 2, l]
                A[0, l] += z1 * e2 - z2 * e1
                A[1, l] += z2 * e0 - z0 * e2
                A[2, l] += z0 * e1 - z1 * e0
            for i in range(3):
                w[i] = dtheta[k, i] / sub
                f[i] = dv[k, i] / sub
            if table:
                for i in range(3):
                    for l in range(3):
                        Cm[i, l] = A[i, 0] * C_bi[k, 0, l] + A[i, 1] * C_bi[k, 1, l] + A[i, 2] * C_bi[k, 2, l]
                w0 = C_bi[k, 0, 0] * w[0] + C_bi[k, 1, 0] * w[1] + C_bi[k, 2, 0] * w[2] + omega_bi_i[k, 0]
                w1 = C_bi[k, 0, 1] * w[0] + C_bi[k, 1, 1] * w[1] + C_bi[k, 2, 1] * w[2] + omega_bi_i[k, 1]
                w2 = C_bi[k, 0, 2] * w[0] + C_bi[k, 1, 2] * w[1] + C_bi[k, 2, 2] * w[2] + omega_bi_i[k, 2]
                f0 = C_bi[k, 0, 0] * f[0] + C_bi[k, 1, 0] * f[1] + C_bi[k, 2, 0] * f[2]
                f1 = C_bi[k, 0, 1] * f[0] + C_bi[k, 1, 1] * f[1] + C_bi[k, 2, 1] * f[2]
                f2 = C_bi[k, 0, 2] * f[0] + C_bi[k, 1, 2] * f[1] + C_bi[k, 2, 2] * f[2]
                w[0], w[1], w[2] = w0, w1, w2
                f[0], f[1], f[2] = f0, f1, f2
            else:
                Cm[:, :] = A
            for i in range(3):
                f_n[s, i] += Cm[i, 0] * f[0] + Cm[i, 1] * f[1] + Cm[i, 2] * f[2]
                for c in range(3):
                    C_bn[s, i, c] += Cm[i, c]
                    for l in range(3):
                        W_g[s, i, c, l] += Cm[i, c] * w[l]
                        W_a[s, i, c, l] += Cm[i, c] * f[l]
                        C2_bn[s, c, i, l] += Cm[i, c] * Cm[l, c]
        C_bn[s] /= m
        f_n[s] /= m
        W_g[s] /= m
        W_a[s] /= m
        C2_bn[s] /= m


def axis_moments(C):
    """c_j c_j^T of each column c_j = C[..., :, j]: (..., 3, 3) -> (..., 3, 3, 3) indexed [j, i, l]."""
    return np.einsum("...ij,...lj->...jil", C, C)


@njit(cache=True)
def _runs(x, tol):
    index = np.empty(x.shape[0], dtype=np.int64)
    ref, run = 0, 0
    for k in range(x.shape[0]):
        for j in range(x.shape[1]):
            if abs(x[k, j] - x[ref, j]) > tol[j]:
                ref, run = k, run + 1
                break
        index[k] = run
    return index


#: the sensor blocks in the order of a compiled model's slots (``model_slots``)
MODEL_BLOCKS = tuple(b[0] for b in SENSOR_BLOCKS)
S_BG, S_GMG, S_SFG, S_MAG, S_BA, S_GMA, S_SFA, S_MAA = range(len(MODEL_BLOCKS))


def model_slots(layout: StateLayout):
    """(8,) int64: the first state of each of ``MODEL_BLOCKS`` in ``layout`` (-1: absent),
    the layout as the compiled model (``system_matrix_into``) reads it."""
    return np.array([layout[b].start if b in layout else -1 for b in MODEL_BLOCKS], dtype=np.int64)


def model_noise(spec: ImuSpec):
    """The spec's numbers the compiled model reads, per triad (gyro, accel) (2, 3) each:
    the Gauss-Markov time constants [s], the white noises' two-sided PSD N^2 and the
    Gauss-Markov drives' PSD 2 sigma^2 / tau."""
    triads = (spec.gyro, spec.accel)
    tau = np.array([np.full(3, t.gm_tau) for t in triads], dtype=float)
    q = np.array([t.noise ** 2 for t in triads], dtype=float)
    gm_q = np.array([2.0 * t.gm_sigma ** 2 / t.gm_tau for t in triads], dtype=float)
    return tau, q, gm_q


@njit(cache=True, nogil=True)
def system_matrix_into(F, slots, gm_tau, lat, h, v, C, f_n, W_g, W_a, vert_mode, tau_v):
    """F (n, n) <- the error dynamics of the module's docstring over one step, at the step's
    means (``Kinematics``: lat, h [rad, m], v (3,) [m/s], C (3, 3) C_bn, f_n (3,) [m/s^2],
    W_g, W_a (3, 3, 3)), the sensor blocks at ``slots`` (``model_slots``), Gauss-Markov time
    constants gm_tau (2, 3) [s] (gyro, accel); the vertical channel's mode and tau_v [s].
    The one home of F: ``system_matrices`` (the truth's steps) and a filter linearising at
    its own estimate (``filters.model_at_estimate``) both call it.  The truth's gravity
    blocks are ``system_matrices``'s."""
    F[:, :] = 0.0
    sl, cl = np.sin(lat), np.cos(lat)
    tl = sl / cl
    R_N, R_E, g = earth.radii_gravity(sl, h)
    RN, RE = R_N + h, R_E + h
    vN, vE = v[0], v[1]
    w_ie = np.array([OMEGA_IE * cl, 0.0, -OMEGA_IE * sl])
    w_en = np.array([vE / RE, -vN / RN, -vE * tl / RE])
    J = np.zeros((3, N_NAV))  # d omega_ie / dx + d omega_en / dx, and 2 d omega_ie + d omega_en
    J2 = np.zeros((3, N_NAV))
    J[0, DLAT] = -OMEGA_IE * sl
    J[2, DLAT] = -OMEGA_IE * cl
    J2[0, DLAT] = 2.0 * J[0, DLAT]
    J2[2, DLAT] = 2.0 * J[2, DLAT]
    for M in (J, J2):  # d omega_en / dx
        M[0, DVE] += 1.0 / RE
        M[0, DH] += -vE / RE**2
        M[1, DVN] += -1.0 / RN
        M[1, DH] += vN / RN**2
        M[2, DVE] += -tl / RE
        M[2, DLAT] += -vE / (RE * cl**2)
        M[2, DH] += vE * tl / RE**2
    # position
    F[DLAT, DVN] = 1.0 / RN
    F[DLAT, DH] = -vN / RN**2
    F[DLON, DVE] = 1.0 / (RE * cl)
    F[DLON, DLAT] = vE * tl / (RE * cl)
    F[DLON, DH] = -vE / (RE**2 * cl)
    F[DH, DVD] = -1.0
    # velocity: f_n x phi, -(2 w_ie + w_en) x dv, [v x] (2 d w_ie + d w_en), gravity
    skew_into(F, DVN, PHIN, f_n)
    skew_into(F, DVN, DVN, -(2.0 * w_ie + w_en))
    for i in range(3):
        a, b = (i + 1) % 3, (i + 2) % 3  # [v x]_ia = -v_b, [v x]_ib = v_a (cyclic)
        for c in range(N_NAV):
            F[DVN + i, c] += -v[b] * J2[a, c] + v[a] * J2[b, c]
    F[DVD, DH] += -2.0 * g / np.sqrt(RN * RE)
    # attitude: -(w_ie + w_en) x phi + d w_in
    S = np.zeros((3, 3))
    skew_into(S, 0, 0, -(w_ie + w_en))
    for i in range(3):
        for c in range(3):
            F[PHIN + i, PHIN + c] += S[i, c]
        for c in range(N_NAV):
            F[PHIN + i, c] += J[i, c]
    if vert_mode == strapdown.VERT_DAMPED:
        F[DVD, DH] += 1.0 / tau_v**2
        F[DH, DH] += -2.0 / tau_v
    # sensor errors: -C_bn d_omega_ib into phi, C_bn d_f_b into dv
    for t in range(2):
        row, sign = (PHIN, -1.0) if t == 0 else (DVN, 1.0)
        W = W_g if t == 0 else W_a
        s_b, s_gm, s_sf, s_ma = slots[4 * t], slots[4 * t + 1], slots[4 * t + 2], slots[4 * t + 3]
        for a in range(3):
            for c in range(3):
                if s_b >= 0:
                    F[row + a, s_b + c] = sign * C[a, c]
                if s_gm >= 0:
                    F[row + a, s_gm + c] = sign * C[a, c]
                if s_sf >= 0:
                    F[row + a, s_sf + c] = sign * W[a, c, c]
            if s_ma >= 0:
                for k in range(6):
                    F[row + a, s_ma + k] = sign * W[a, OFFDIAG[k][0], OFFDIAG[k][1]]
        if s_gm >= 0:
            for c in range(3):
                F[s_gm + c, s_gm + c] = -1.0 / gm_tau[t, c]
    if vert_mode == strapdown.VERT_HOLD:  # h and v_D are reset every step: no error dynamics
        F[DH, :] = 0.0
        F[DVD, :] = 0.0


@njit(cache=True, nogil=True)
def process_noise_into(Q, slots, q, gm_q, C2, vert_mode):
    """Q (n, n) <- the continuous process noise G Q G^T of one step [per s]: the white
    noises' PSD q (2, 3) (gyro, accel; N^2) through the step mean of C_bn diag(q) C_bn^T
    (C2 (3, 3, 3), ``Kinematics.C2_bn``), each Gauss-Markov block at ``slots`` driven with
    gm_q (2, 3) (2 sigma^2 / tau); none on v_D when the vertical channel is held.  The one
    home of Q, as ``system_matrix_into`` is of F."""
    Q[:, :] = 0.0
    for t in range(2):
        row = PHIN if t == 0 else DVN
        for i in range(3):
            for l in range(3):
                s = 0.0
                for j in range(3):
                    s += C2[j, i, l] * q[t, j]
                Q[row + i, row + l] = s
        s_gm = slots[4 * t + 1]
        if s_gm >= 0:
            for c in range(3):
                Q[s_gm + c, s_gm + c] = gm_q[t, c]
    if vert_mode == strapdown.VERT_HOLD:
        Q[DVD, :] = 0.0
        Q[:, DVD] = 0.0


@njit(cache=True, nogil=True)
def _system_matrices(F, slots, gm_tau, lat, h, v, C, f_n, W_g, W_a, vert_mode, tau_v):
    for k in range(F.shape[0]):
        system_matrix_into(F[k], slots, gm_tau, lat[k], h[k], v[k], C[k], f_n[k], W_g[k], W_a[k],
                           vert_mode, tau_v)


@njit(cache=True, nogil=True)
def _process_noises(Q, slots, q, gm_q, C2, vert_mode):
    for k in range(Q.shape[0]):
        process_noise_into(Q[k], slots, q, gm_q, C2[k], vert_mode)


def system_matrices(layout: StateLayout, kin: Kinematics, spec: ImuSpec,
                    vertical=strapdown.HOLD):
    """F (N, n, n) of each step: the error dynamics above, averaged over the step
    (``system_matrix_into`` per step, then the truth's gravity blocks).

    vertical: the ``strapdown.VerticalChannel`` of the mechanization."""
    N, n = len(kin), layout.n
    F = np.zeros((N, n, n))
    tau, _, _ = model_noise(spec)
    c = np.ascontiguousarray
    _system_matrices(F, model_slots(layout), tau, c(kin.lat, dtype=float), c(kin.h, dtype=float),
                     c(kin.v_n, dtype=float), c(kin.C_bn), c(kin.f_n), c(kin.W_g), c(kin.W_a),
                     vertical.mode, float(vertical.tau_s))
    _gravity_dynamics(F, layout, kin, spec.gravity)
    if vertical.mode == strapdown.VERT_HOLD:  # the gravity rows too
        F[:, DH, :] = 0.0
        F[:, DVD, :] = 0.0
    return F


def _gravity_dynamics(F, layout, kin, field):
    """The gravity field's rows and columns of F (``truth.gravity``): the residual
    disturbance delta_g enters the velocity errors as d_g = -delta_g; a Gauss-Markov
    component's states move with the distance travelled, d x / dt = speed A x; the
    deterministic residual's amplitude is constant, its column -dg_n of the step."""
    for c, name in enumerate(GRAVITY_BLOCKS):
        if name in layout:
            s = layout[name]
            F[:, DVN + c, s.start] = -1.0
            F[:, s, s] = kin.speed[:, None, None] * field.random.A
    if GRAVITY_FIELD in layout:
        F[:, VEL, layout[GRAVITY_FIELD].start] = -kin.dg_n


def process_noise(layout: StateLayout, kin: Kinematics, spec: ImuSpec,
                  vertical=strapdown.HOLD):
    """Continuous process-noise covariance in state space, G Q G^T (N, n, n) [per s]
    (``process_noise_into`` per step, then the truth's gravity drive)."""
    N, n = len(kin), layout.n
    Q = np.zeros((N, n, n))
    _, q, gm_q = model_noise(spec)
    _process_noises(Q, model_slots(layout), q, gm_q, np.ascontiguousarray(kin.C2_bn), vertical.mode)
    g = spec.gravity
    for c, block in enumerate(GRAVITY_BLOCKS):
        if block in layout and g.random is not None:  # the drive in distance, per second
            last = layout[block].stop - 1
            Q[:, last, last] = kin.speed * (g.fraction * g.random.sigma[c]) ** 2 * g.random.unit_drive
    return Q


def position_to_metres(lat, h):
    """Rows mapping (dlat, dlon, dh) to (north, east, down) error [m], shape (N, 3, 3)."""
    R_N, R_E = earth.radii(lat)
    T = np.zeros(np.shape(lat) + (3, 3))
    T[..., 0, 0] = R_N + h
    T[..., 1, 1] = (R_E + h) * np.cos(lat)
    T[..., 2, 2] = -1.0
    return T
