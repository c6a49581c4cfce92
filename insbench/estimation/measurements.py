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

import numpy as np
import scipy.linalg

from insbench import earth
from insbench.attitude import skew
from insbench.earth import OMEGA_IE
from insbench.estimation import errormodel
from insbench.ins import strapdown
from insbench.truth import trajectory as truth_cols


class MeasurementModel(ABC):
    """An aid's measurement model.  layout: the filter's ``errormodel.StateLayout``;
    outages: (start, end) windows [s] in which it has no measurement.  Subclasses set
    ``size`` and their ``H``; the base keeps the outages."""

    size: int

    def __init__(self, layout, outages=()):
        self.layout = layout
        self.outages = tuple((float(a), float(b)) for a, b in outages)

    def available(self, t):
        return not any(a <= t < b for a, b in self.outages)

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
        self.H[0, errormodel.DVN] = self.H[1, errormodel.DVE] = 1.0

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
        self.H[0, errormodel.DLAT] = R_N + h0
        self.H[1, errormodel.DLON] = (R_E + h0) * np.cos(lat0)

    def _measure(self, ins, truth, rng):
        w = rng.standard_normal(2)
        H = self.H
        z = np.array([(ins[strapdown.LAT] - truth[truth_cols.LAT]) * H[0, errormodel.DLAT]
                      - self.sigma * w[0],
                      (ins[strapdown.LON] - truth[truth_cols.LON]) * H[1, errormodel.DLON]
                      - self.sigma * w[1]])
        return z, H, self.R


def _dcm(ins):
    """C_bn of the INS state (its quaternion, unit by construction), for one state: the
    closed form of ``attitude.quat_to_dcm`` on plain floats (a measurement model is asked at
    every update; the vectorised form costs ten times more for one quaternion)."""
    w, x, y, z = ins[strapdown.Q0], ins[strapdown.Q0 + 1], ins[strapdown.Q0 + 2], ins[strapdown.Q0 + 3]
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


class _Recorded(MeasurementModel):
    """A model of a simulated aid's record (``sensors.aids``): its measurement at the record's
    epoch t, nothing at a time without one, where the record is invalid, or in ``outages``.
    The lever arm l_b [m] (body) and, for velocities, the IMU interval ``dt`` [s]: the body
    rate omega_ib^b is the INS's last gyro increment over dt (what a real INS has)."""

    def __init__(self, layout, record, lever_arm=(0.0, 0.0, 0.0), dt=None, outages=()):
        super().__init__(layout, outages)
        self.record = record
        self.lever_arm = np.asarray(lever_arm, dtype=float)
        self.dt = dt
        self._index = {round(float(x) * 1e6): k for k, x in enumerate(record.t)}

    def measure(self, t, ins, truth, rng):
        k = self._index.get(round(float(t) * 1e6))
        if k is None or not self.record.valid[k] or not self.available(t):
            return None
        return self.at(k, ins)

    def _measure(self, ins, truth, rng):  # (measure looks the record up itself)
        raise NotImplementedError

    @abstractmethod
    def at(self, k, ins):
        """(z, H, R) of record entry k against the INS state ``ins``."""

    def _point_velocity(self, ins):
        """(C_bn, v_l): the INS's attitude and its velocity of the point at the lever arm,
        v_l = v + C_bn (omega_eb x l), omega_eb^b = dtheta / dt - C_bn^T omega_ie^n."""
        C = _dcm(ins)
        v = ins[strapdown.V]
        if not np.any(self.lever_arm):
            return C, v.copy()
        w_ib = ins[strapdown.DTH_P0:strapdown.DTH_P0 + 3] / self.dt
        lat = ins[strapdown.LAT]
        w_ie = np.array([OMEGA_IE * np.cos(lat), 0.0, -OMEGA_IE * np.sin(lat)])  # earth.omega_ie_n
        w_eb = w_ib - C.T @ w_ie
        return C, v + C @ np.cross(w_eb, self.lever_arm)


class GnssPosition(_Recorded):
    """GNSS antenna position (``sensors.aids.GnssRecord``) against the INS's, in metres
    north, east, down:

        z = r_INS + C_bn,INS l_b - r_GNSS  (lat, lon scaled by R_N + h, (R_E + h) cos lat; -h),

    so that z = H x - e with H = [diag(R_N + h, (R_E + h) cos lat, -1) on dlat, dlon, dh;
    skew(C_bn l_b) on phi] (the phi-angle: C_INS l = (I - [phi x]) C l = C l + (C l) x phi),
    R the sigma the receiver reports."""

    size = 3

    @property
    def R(self):
        return np.diag(np.square(self.record.reported_sigma))

    def at(self, k, ins):
        lat, h = ins[strapdown.LAT], ins[strapdown.HGT]
        R_N, R_E = earth.radii(lat)
        arm = _dcm(ins) @ self.lever_arm
        rec = self.record
        z = np.array([(lat - rec.lat[k]) * (R_N + h) + arm[0],
                      (ins[strapdown.LON] - rec.lon[k]) * (R_E + h) * np.cos(lat) + arm[1],
                      -(h - rec.h[k]) + arm[2]])
        H = np.zeros((3, self.layout.n))
        H[0, errormodel.DLAT] = R_N + h
        H[1, errormodel.DLON] = (R_E + h) * np.cos(lat)
        H[2, errormodel.DH] = -1.0
        H[:, errormodel.ATT] = skew(arm)
        return z, H, self.R


class GnssVelocity(_Recorded):
    """GNSS antenna velocity against the INS's at the antenna [m/s], NED:
    z = v_l,INS - v_GNSS, H = [I on dv; skew(C_bn (omega_eb x l)) on phi] (the gyro errors'
    effect on the lever-arm term, omega errors times l, is below the noise and left out)."""

    size = 3

    @property
    def R(self):
        return np.diag([self.record.reported_velocity_sigma**2] * 3)

    def at(self, k, ins):
        C, v_l = self._point_velocity(ins)
        H = np.zeros((3, self.layout.n))
        H[:, errormodel.VEL] = np.eye(3)
        H[:, errormodel.ATT] = skew(v_l - ins[strapdown.V])
        return v_l - self.record.v_n[k], H, self.R


class SpeedLog(_Recorded):
    """Speed-log speed against the INS's speed along the fore axis at the log [m/s]:
    z = (C_bn^T v_l)_x - s = (C^T v + omega_eb x l)_x - s; with C_INS^T = C^T (I + [phi x]),
    H = [C[:, 0] on dv; -(C^T [v x])_x on phi] (the lever-arm term is body-frame: no phi).  The current, scale factor and bias are not modelled (the
    filter cannot see them: a mismatch, as for a real log); ``sigma`` [m/s] is what the filter
    is told."""

    size = 1

    def __init__(self, layout, record, sigma, lever_arm=(0.0, 0.0, 0.0), dt=None, outages=()):
        super().__init__(layout, record, lever_arm, dt, outages)
        self.sigma = float(sigma)

    @property
    def R(self):
        return np.array([[self.sigma**2]])

    def at(self, k, ins):
        C, v_l = self._point_velocity(ins)
        H = np.zeros((1, self.layout.n))
        H[0, errormodel.VEL] = C[:, 0]
        H[0, errormodel.ATT] = -(C[:, 0] @ skew(ins[strapdown.V]))
        return np.array([C[:, 0] @ v_l - self.record.speed[k]]), H, self.R


class DvlVelocity(_Recorded):
    """DVL bottom-track velocity against the INS's at the DVL, in the body frame [m/s]:
    z = C_bn^T v_l - v_DVL = C^T v + omega_eb x l - v_DVL, H = [C^T on dv; -C^T [v x] on phi].  Scale factor and
    misalignment are not modelled; ``sigma`` [m/s] per axis is what the filter is told."""

    size = 3

    def __init__(self, layout, record, sigma, lever_arm=(0.0, 0.0, 0.0), dt=None, outages=()):
        super().__init__(layout, record, lever_arm, dt, outages)
        self.sigma = float(sigma)

    @property
    def R(self):
        return np.diag([self.sigma**2] * 3)

    def at(self, k, ins):
        C, v_l = self._point_velocity(ins)
        H = np.zeros((3, self.layout.n))
        H[:, errormodel.VEL] = C.T
        H[:, errormodel.ATT] = -C.T @ skew(ins[strapdown.V])
        return C.T @ v_l - self.record.v_b[k], H, self.R


def stacked(models):
    """(H, R) of several models measured together: H stacked, R block-diagonal."""
    return np.vstack([m.H for m in models]), scipy.linalg.block_diag(*[m.R for m in models])
