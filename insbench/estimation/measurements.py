"""Measurement models: what an aid says at a time, as ``(z, H, R)`` or ``None``.

A model is one object per aid.  ``measure(t, ins, truth, rng)`` takes the time t [s from
t = 0], the INS state vector ``ins`` (``ins.strapdown`` layout), the true record
``truth`` at t (``truth.trajectory`` columns) and the run's aiding Generator, and returns

* z (m,): the measurement as INS minus aid (so that z = H x + v for the error state x of
  ``filters``, computed minus true), H (m, n) in the filter's layout, R (m, m) [SI]; or
* ``None`` when the aid has nothing at t (inside one of its ``outages``).

The aid's own noise is drawn from ``rng`` in the order the models are asked, so a run's
measurements depend on its seed only.
"""

from abc import ABC, abstractmethod

from numba import njit
import numpy as np
import scipy.linalg

from insbench import attitude, earth
from insbench.earth import OMEGA_IE
from insbench.estimation import errormodel
from insbench.ins import strapdown
from insbench.truth import trajectory as truth_cols


class MeasurementModel(ABC):
    """An aid's measurement model.  layout: the filter's ``errormodel.StateLayout``;
    outages: (start, end) windows [s] in which it has no measurement.  Subclasses set
    ``size`` and their ``H``; the base keeps the outages."""

    size: int
    #: its arithmetic runs in the runner's compiled aided loop (a recorded aid's kind of
    #: ``measure_into``); any other model is asked through ``measure``, epoch by epoch
    compiled = False

    def __init__(self, layout, outages=()):
        self.layout = layout
        self.outages = tuple((float(a), float(b)) for a, b in outages)

    def available(self, t):
        return not any(a <= t < b for a, b in self.outages)

    @property
    def names(self):
        """The names of its rows (its innovation series): ClassName_i unless it says."""
        return tuple(f"{type(self).__name__}_{i}" for i in range(self.size))

    def measure(self, t, ins, truth, rng):
        """(z (m,), H (m, n), R (m, m)) or None (no measurement at t)."""
        if not self.available(t):
            return None
        return self._measure(ins, truth, rng)

    @abstractmethod
    def _measure(self, ins, truth, rng):
        ...

    H: np.ndarray = None  #: (m, n) the measurement matrix where it is constant (else None)

    @property
    @abstractmethod
    def R(self):
        """(m, m) the noise covariance the filter is told."""

    @property
    def R_true(self):
        """(m, m) the covariance of the aid's actual noise (what a covariance analysis
        drives the true errors with); the told R unless the aid says otherwise."""
        return self.R


class _WhiteReference(MeasurementModel):
    """A reference with white noise of one sigma on each of its ``size`` rows."""

    def __init__(self, layout, sigma, outages=()):
        super().__init__(layout, outages)
        self.sigma = float(sigma)
        self.H = np.zeros((self.size, layout.n))

    @property
    def R(self):
        return np.diag([self.sigma**2] * self.size)


class ReferenceVelocity(_WhiteReference):
    """Horizontal velocity against a reference (zero at the quay, or an external velocity):
    z = v_INS - (v_true + sigma w) [m/s], north and east; w ~ N(0, I)."""

    size = 2

    def __init__(self, layout, sigma, outages=()):
        super().__init__(layout, sigma, outages)
        J = np.zeros((3, layout.n))  # the NED velocity's rows; north and east kept
        errormodel.ned_velocity_jacobian_into(J, 0, np.zeros(3))
        self.H[:] = J[:2]

    def _measure(self, ins, truth, rng):
        w = rng.standard_normal(2)
        z = np.array([ins[strapdown.VN] - truth[truth_cols.VN] - self.sigma * w[0],
                      ins[strapdown.VE] - truth[truth_cols.VE] - self.sigma * w[1]])
        return z, self.H, self.R


class ReferencePosition(_WhiteReference):
    """Horizontal position against a reference, in metres north and east:
    z = (lat_INS - lat_true) (R_N + h) - sigma w_N, (lon_INS - lon_true) (R_E + h) cos lat
    - sigma w_E [m], the radii taken at the linearisation point (lat0, h0) [rad, m]: the
    alignment site (the ship moves a few km in an hour; the scale changes by 1e-3 of it)."""

    size = 2

    def __init__(self, layout, sigma, lat0, h0, outages=()):
        super().__init__(layout, sigma, outages)
        R_N, R_E = earth.radii(lat0)
        self.m_lat, self.m_lon = R_N + h0, (R_E + h0) * np.cos(lat0)  # [m/rad]
        J = np.zeros((3, layout.n))  # the NED position's rows; north and east kept
        errormodel.position_jacobian_into(J, 0, self.m_lat, self.m_lon, np.zeros(3))
        self.H[:] = J[:2]

    def _measure(self, ins, truth, rng):
        w = rng.standard_normal(2)
        z = np.array([(ins[strapdown.LAT] - truth[truth_cols.LAT]) * self.m_lat - self.sigma * w[0],
                      (ins[strapdown.LON] - truth[truth_cols.LON]) * self.m_lon - self.sigma * w[1]])
        return z, self.H, self.R


# --- the recorded aids' arithmetic, once, compiled (the Python models and the runner's
# compiled aided loop both call it) -------------------------------------------------
#: kinds of recorded aid: the row of ``measure_into`` that computes each
GNSS_POSITION, GNSS_VELOCITY, SPEED_LOG, DVL_VELOCITY = 0, 1, 2, 3
#: rows of each kind's measurement, and their names (the innovation series of a study)
KIND_SIZE = (3, 3, 1, 3)
KIND_NAMES = (("gnss_N", "gnss_E", "gnss_D"), ("gnss_vN", "gnss_vE", "gnss_vD"), ("speed_log",),
              ("dvl_x", "dvl_y", "dvl_z"))


def innovation_names(models):
    """The names of the rows of ``models`` measured together (each model's ``names``: a
    recorded aid's by its kind, any other model's as it says, else ClassName_i)."""
    return tuple(n for m in models for n in m.names)


@njit(cache=True, nogil=True)
def measure_into(kind, ins, value, lever, dt, z, H):
    """One recorded aid's measurement against the INS state ``ins``: z[:size] and
    H[:size] (H zero on entry; its rows the error model's Jacobians, ``errormodel.*_jacobian_into``:
    this code names no state) (see each model's class for its equation).  value (3,): the record's entry (GNSS: lat, lon, h [rad, rad,
    m]; GNSS velocity: v_n; speed log: speed, 0, 0; DVL: v_b) [SI]; lever (3,) the lever
    arm l_b [m]; dt [s]: the IMU interval (the body rate is the last gyro increment / dt)."""
    C = np.empty((3, 3))
    attitude.unit_quat_dcm_into(ins[strapdown.Q0:strapdown.Q0 + 4], C)  # unit by construction
    lat, h = ins[strapdown.LAT], ins[strapdown.HGT]
    if kind == GNSS_POSITION:
        arm = C @ lever
        R_N, R_E, _ = earth.radii_gravity(np.sin(lat), 0.0)
        m_lat, m_lon = R_N + h, (R_E + h) * np.cos(lat)
        z[0] = (lat - value[0]) * m_lat + arm[0]
        z[1] = (ins[strapdown.LON] - value[1]) * m_lon + arm[1]
        z[2] = -(h - value[2]) + arm[2]
        errormodel.position_jacobian_into(H, 0, m_lat, m_lon, arm)
        return
    # velocities at the lever arm: v_l = v + C (omega_eb x l), omega_eb = dtheta/dt - C^T omega_ie
    v = ins[strapdown.VN:strapdown.VD + 1]
    wl = np.zeros(3)  # omega_eb x l, body frame
    if lever[0] != 0.0 or lever[1] != 0.0 or lever[2] != 0.0:
        w_ie_n, w_ie_d = OMEGA_IE * np.cos(lat), -OMEGA_IE * np.sin(lat)  # earth.omega_ie_n
        w = np.empty(3)
        for i in range(3):
            w[i] = ins[strapdown.DTH_P0 + i] / dt - (C[0, i] * w_ie_n + C[2, i] * w_ie_d)
        wl[0] = w[1] * lever[2] - w[2] * lever[1]
        wl[1] = w[2] * lever[0] - w[0] * lever[2]
        wl[2] = w[0] * lever[1] - w[1] * lever[0]
    if kind == GNSS_VELOCITY:
        arm_v = C @ wl
        for i in range(3):
            z[i] = v[i] + arm_v[i] - value[i]
        errormodel.ned_velocity_jacobian_into(H, 0, arm_v)
        return
    # body-frame velocities (the speed log's fore axis, the DVL's three)
    Sv = np.zeros((3, 3))
    errormodel.skew_into(Sv, 0, 0, v)
    rows = 1 if kind == SPEED_LOG else 3
    for i in range(rows):
        vb = C[0, i] * v[0] + C[1, i] * v[1] + C[2, i] * v[2]
        z[i] = vb + wl[i] - value[i]
    errormodel.body_velocity_jacobian_into(H, 0, C, Sv, rows)


def epoch_keys(t):
    """The integer microsecond of each time t [s] (rounded half to even): how a record's
    epochs and the filter's update times are matched."""
    return np.rint(np.asarray(t, dtype=float) * 1e6).astype(np.int64)


class _Recorded(MeasurementModel):
    """A model of a simulated aid's record (``sensors.aids``): its measurement at the record's
    epoch t, nothing at a time without one, where the record is invalid, or in ``outages``.
    The lever arm l_b [m] (body) and, for velocities, the IMU interval ``dt`` [s]: the body
    rate omega_ib^b is the INS's last gyro increment over dt (what a real INS has).

    Subclasses name their ``kind`` (a row of ``measure_into``, which holds the arithmetic)
    and the record's ``values`` (K, 3) it compares with."""

    kind: int
    compiled = True

    def __init__(self, layout, record, lever_arm=(0.0, 0.0, 0.0), dt=None, outages=()):
        super().__init__(layout, outages)
        self.record = record
        self.lever_arm = np.asarray(lever_arm, dtype=float)
        self.dt = 0.0 if dt is None else float(dt)
        if np.any(self.lever_arm) and not self.dt and self.kind != GNSS_POSITION:
            raise ValueError(f"{type(self).__name__}: a lever arm needs the IMU interval dt")
        self.size = KIND_SIZE[self.kind]
        self.values = np.ascontiguousarray(self._values(record), dtype=float)
        keys = epoch_keys(record.t)
        self._index = dict(zip(keys.tolist(), range(len(keys))))  # the last entry of a key
        self._order = np.argsort(keys, kind="stable")
        self._keys = keys[self._order]
        self._R = None  # the told R, made at the first measurement (``at``)

    @property
    def names(self):
        return KIND_NAMES[self.kind]

    def row(self, t):
        """The record entry measured at t, or -1 (no entry, invalid, or in an outage)."""
        k = self._index.get(int(epoch_keys(t)))
        if k is None or not self.record.valid[k] or not self.available(t):
            return -1
        return k

    def rows(self, t):
        """``row`` at each time of t (K,) at once: (K,) int64."""
        t = np.asarray(t, dtype=float)
        if not len(self._keys):  # a record with no epoch in the span
            return np.full(t.shape, -1, dtype=np.int64)
        keys = epoch_keys(t)
        at = np.searchsorted(self._keys, keys, side="right") - 1  # the last entry of a key
        found = (at >= 0) & (self._keys[np.maximum(at, 0)] == keys)
        k = np.where(found, self._order[np.maximum(at, 0)], -1)
        found[found] = self.record.valid[k[found]]
        for a, b in self.outages:
            found &= ~((a <= t) & (t < b))
        return np.where(found, k, -1)

    def measure(self, t, ins, truth, rng):
        k = self.row(t)
        return None if k < 0 else self.at(k, ins)

    def _measure(self, ins, truth, rng):  # (measure looks the record up itself)
        raise NotImplementedError

    def at(self, k, ins):
        """(z, H, R) of record entry k against the INS state ``ins``."""
        z, H = np.empty(self.size), np.zeros((self.size, self.layout.n))
        measure_into(self.kind, ins, self.values[k], self.lever_arm, self.dt, z, H)
        if self._R is None:  # the told R of a recorded aid is constant: made once
            self._R = self.R
        return z, H, self._R

    @abstractmethod
    def _values(self, record):
        """(K, 3) the record's entries that ``measure_into`` compares with."""


class GnssPosition(_Recorded):
    """GNSS antenna position (``sensors.aids.GnssRecord``) against the INS's, in metres
    north, east, down:

        z = r_INS + C_bn,INS l_b - r_GNSS  (lat, lon scaled by R_N + h, (R_E + h) cos lat; -h),

    so that z = H x - e with H = [diag(R_N + h, (R_E + h) cos lat, -1) on dlat, dlon, dh;
    skew(C_bn l_b) on phi] (the phi-angle: C_INS l = (I - [phi x]) C l = C l + (C l) x phi),
    R the sigma the receiver reports."""

    kind = GNSS_POSITION

    @property
    def R(self):
        return np.diag(np.square(self.record.reported_sigma))

    @property
    def R_true(self):
        """The drawn error's variance (white and Gauss-Markov together: a covariance analysis
        without Gauss-Markov states takes it as white)."""
        return self.R / self.record.reported_scale**2

    def _values(self, record):
        return np.column_stack([record.lat, record.lon, record.h])


class GnssVelocity(_Recorded):
    """GNSS antenna velocity against the INS's at the antenna [m/s], NED:
    z = v_l,INS - v_GNSS, H = [I on dv; skew(C_bn (omega_eb x l)) on phi] (the gyro errors'
    effect on the lever-arm term, omega errors times l, is below the noise and left out)."""

    kind = GNSS_VELOCITY

    @property
    def R(self):
        return np.diag([self.record.reported_velocity_sigma**2] * 3)

    @property
    def R_true(self):
        return self.R / self.record.reported_scale**2

    def _values(self, record):
        return record.v_n


class SpeedLog(_Recorded):
    """Speed-log speed against the INS's speed along the fore axis at the log [m/s]:
    z = (C_bn^T v_l)_x - s = (C^T v + omega_eb x l)_x - s; with C_INS^T = C^T (I + [phi x]),
    H = [C[:, 0] on dv; -(C^T [v x])_x on phi] (the lever-arm term is body-frame: no phi).
    The current, scale factor and bias are not modelled (the filter cannot see them: a
    mismatch, as for a real log); ``sigma`` [m/s] is what the filter is told."""

    kind = SPEED_LOG

    def __init__(self, layout, record, sigma, lever_arm=(0.0, 0.0, 0.0), dt=None, outages=()):
        super().__init__(layout, record, lever_arm, dt, outages)
        self.sigma = float(sigma)

    @property
    def R(self):
        return np.array([[self.sigma**2]])

    def _values(self, record):
        return np.column_stack([record.speed, np.zeros((len(record.speed), 2))])


class DvlVelocity(_Recorded):
    """DVL bottom-track velocity against the INS's at the DVL, in the body frame [m/s]:
    z = C_bn^T v_l - v_DVL = C^T v + omega_eb x l - v_DVL, H = [C^T on dv; -C^T [v x] on phi].
    Scale factor and misalignment are not modelled; ``sigma`` [m/s] per axis is what the
    filter is told."""

    kind = DVL_VELOCITY

    def __init__(self, layout, record, sigma, lever_arm=(0.0, 0.0, 0.0), dt=None, outages=()):
        super().__init__(layout, record, lever_arm, dt, outages)
        self.sigma = float(sigma)

    @property
    def R(self):
        return np.diag([self.sigma**2] * 3)

    def _values(self, record):
        return record.v_b


def stacked(models):
    """(H, R) of several models measured together: H stacked, R block-diagonal."""
    return np.vstack([m.H for m in models]), scipy.linalg.block_diag(*[m.R for m in models])
