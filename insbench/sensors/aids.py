"""Aiding sensors simulated from the exact truth: GNSS, speed log (EM log) and DVL.

Each aid has its specification (SI, built from the scenario's field units by
``scenario.schema``), its own rate, a lever arm l_b [m] (body frame, from the IMU to the
sensor) where physical, an outage schedule (:class:`Outages`), and draws every error
from its own Generator (one stream per run and aid, ``runs.seeding``).  The functions
return the measurements at the aid's epochs inside the simulated span, with a ``valid``
mask that is False inside the outages (the measurement models then return nothing).
Each takes ``at``, the truth at its epochs (``truth_at_epochs``), where the caller has it
already: the runs of a batch measure the same truth, so a batch evaluates it once.

Frames and conventions as in ``insbench.earth``: NED, body FRD, C_bn body to navigation.
The velocity of a point at l_b relative to the Earth, resolved in n, is

    v_l = v_n + C_bn (omega_eb^b x l_b),   omega_eb^b = omega_nb^b + C_bn^T omega_en^n,

(the derivative of r + C_be l_b in the e frame; omega_en^n the transport rate).

* **GNSS** (antenna at l_b): position error per NED axis = white (sigma_white) plus a
  first-order Gauss-Markov (sigma_gm, tau_gm; stationary at the start), in metres; with
  probability ``outlier_probability`` an epoch gets an extra N(0, outlier_sigma^2) on every
  axis.  Velocity (optional, ``velocity_sigma`` > 0): v_l plus white noise.  The sigma
  the receiver *reports* (``reported_scale`` times the true one) may differ from the
  truth (mismatch studies).
* **Speed log** (at l_b): speed through water along the ship's fore axis,
  s = (1 + k) u_x + b + sigma w, u = C_bn^T (v_l - c_n), with the sea current c_n
  (north, east; constant plus a Gauss-Markov per axis), scale-factor error k and bias b
  drawn once per run.  The log cannot tell the current from the ship's motion.
* **DVL** bottom track (at l_b): the body-frame velocity over ground,
  v_dvl = (1 + k) (I - [mu x]) C_bn^T v_l + sigma w, with scale factor k and the
  mounting misalignment mu (3 angles) drawn once per run; ``outages`` are the losses of
  bottom lock.
"""

from dataclasses import dataclass, field

import numpy as np

from insbench import earth
from insbench.attitude import euler_to_dcm, skew
from insbench.truth import trajectory as truth_cols


@dataclass(frozen=True)
class Outages:
    """When an aid has nothing: ``windows`` [(start, end)] [s from t = 0], and a periodic
    gap of ``length`` every ``period`` from ``start`` (period 0: none)."""
    windows: tuple = ()
    period: float = 0.0
    length: float = 0.0
    start: float = 0.0

    def inside(self, t):
        """(N,) bool: t [s] falls in an outage."""
        t = np.asarray(t, dtype=float)
        out = np.zeros(t.shape, dtype=bool)
        for a, b in self.windows:
            out |= (t >= a) & (t < b)
        if self.period > 0.0 and self.length > 0.0:
            phase = t - self.start
            out |= (phase >= 0.0) & (np.mod(phase, self.period) < self.length)
        return out


@dataclass(frozen=True)
class GnssSpec:
    rate_hz: float = 1.0
    sigma_white: tuple = (1.5, 1.5, 3.0)  #: [m] north, east, down
    sigma_gm: tuple = (0.0, 0.0, 0.0)  #: [m]
    tau_gm: float = 300.0  #: [s]
    velocity_sigma: float = 0.0  #: [m/s] per axis; 0: no velocity
    lever_arm: tuple = (0.0, 0.0, 0.0)  #: [m] body frame
    outlier_probability: float = 0.0
    outlier_sigma: float = 0.0  #: [m]
    reported_scale: float = 1.0  #: the receiver's sigma / the true sigma
    outages: Outages = field(default_factory=Outages)


@dataclass(frozen=True)
class SpeedLogSpec:
    rate_hz: float = 1.0
    sigma: float = 0.05  #: [m/s] white noise
    bias_sigma: float = 0.0  #: [m/s]
    scale_factor_sigma: float = 0.0  #: [-]
    current: tuple = (0.0, 0.0)  #: [m/s] north, east, constant
    current_gm_sigma: float = 0.0  #: [m/s] per axis
    current_gm_tau: float = 3600.0  #: [s]
    lever_arm: tuple = (0.0, 0.0, 0.0)
    outages: Outages = field(default_factory=Outages)


@dataclass(frozen=True)
class DvlSpec:
    rate_hz: float = 1.0
    sigma: float = 0.01  #: [m/s] per axis
    scale_factor_sigma: float = 0.0  #: [-]
    misalignment_sigma: float = 0.0  #: [rad] per axis
    lever_arm: tuple = (0.0, 0.0, 0.0)
    outages: Outages = field(default_factory=Outages)  #: losses of bottom lock


def epochs(rate_hz, t_start, t_end):
    """The aid's epochs k / rate in (t_start, t_end] [s] (whole multiples of its interval)."""
    k0 = int(np.floor(t_start * rate_hz + 1e-9)) + 1
    k1 = int(np.floor(t_end * rate_hz + 1e-9))
    return np.arange(k0, k1 + 1) / rate_hz


def gauss_markov(rng, n, sigma, tau, dt):
    """(n, k) first-order Gauss-Markov sequences, stationary (started at N(0, sigma^2)):
    m_{j+1} = phi m_j + sigma sqrt(1 - phi^2) w_j, phi = exp(-dt / tau); sigma (k,).
    (scipy.signal imported here: it costs about 1 s of every process's start.)"""
    from scipy.signal import lfilter
    sigma = np.atleast_1d(np.asarray(sigma, dtype=float))
    phi = np.exp(-dt / tau)
    w = rng.standard_normal((n, sigma.size))
    w[0] *= 1.0 / np.sqrt(1.0 - phi**2)  # the stationary start: m_0 ~ N(0, sigma^2)
    return lfilter([1.0], [1.0, -phi], w, axis=0) * sigma * np.sqrt(1.0 - phi**2)


def truth_at_epochs(rate_hz, trajectory, t_start, t_end):
    """(t (N,), truth records (N, 10), C_bn (N, 3, 3)) at an aid's epochs in (t_start, t_end]:
    what every run of a batch measures (its errors differ, the truth does not), so a batch
    evaluates it once and hands it to each run's simulator (``at=``)."""
    t = epochs(rate_hz, t_start, t_end)
    truth = trajectory.at(t)
    C = euler_to_dcm(truth[:, truth_cols.YAW], truth[:, truth_cols.PITCH], truth[:, truth_cols.ROLL])
    return t, truth, C


def point_velocity(trajectory, truth, times, lever_arm):
    """v_l (N, 3) [m/s]: the Earth-relative velocity of the point at ``lever_arm`` [m, body],
    resolved in n, from the exact truth at ``times`` (records ``truth``)."""
    l_b = np.asarray(lever_arm, dtype=float)
    v = truth[:, truth_cols.VEL]
    if not np.any(l_b):
        return v.copy()
    C = euler_to_dcm(truth[:, truth_cols.YAW], truth[:, truth_cols.PITCH], truth[:, truth_cols.ROLL])
    w_nb = trajectory.body_rates_at(times, truth)
    w_en = earth.omega_en_n(truth[:, truth_cols.LAT], truth[:, truth_cols.H], v)
    w_eb = w_nb + np.einsum("kji,kj->ki", C, w_en)
    return v + np.einsum("kij,kj->ki", C, np.cross(w_eb, l_b))


def _offset_position(truth, d_ned):
    """(lat, lon, h) of the truth moved by d_ned (N, 3) [m] north, east, down."""
    lat, h = truth[:, truth_cols.LAT], truth[:, truth_cols.H]
    R_N, R_E = earth.radii(lat)
    return (lat + d_ned[:, 0] / (R_N + h), truth[:, truth_cols.LON] + d_ned[:, 1] / ((R_E + h) * np.cos(lat)),
            h - d_ned[:, 2])


@dataclass
class GnssRecord:
    """GNSS measurements at t (N,) [s]: lat, lon [rad], h [m] of the antenna, v_n (N, 3) or
    None, the NED position errors drawn (N, 3) [m], the sigmas the receiver reports (position
    (3,) [m], velocity [m/s] per axis), and valid (N,) (False in outages)."""
    t: np.ndarray
    lat: np.ndarray
    lon: np.ndarray
    h: np.ndarray
    v_n: np.ndarray
    error_ned: np.ndarray
    reported_sigma: np.ndarray
    valid: np.ndarray
    reported_velocity_sigma: float = 0.0
    reported_scale: float = 1.0  #: the reported sigma / the true one (``GnssSpec.reported_scale``)


def simulate_gnss(spec: GnssSpec, trajectory, rng, t_start, t_end, at=None):
    """GNSS measurements of one run over (t_start, t_end] (see the module docstring)."""
    t, truth, C = at or truth_at_epochs(spec.rate_hz, trajectory, t_start, t_end)
    n = len(t)
    err = np.asarray(spec.sigma_white) * rng.standard_normal((n, 3))
    if np.any(spec.sigma_gm):
        err += gauss_markov(rng, n, spec.sigma_gm, spec.tau_gm, 1.0 / spec.rate_hz)
    if spec.outlier_probability > 0.0:
        hit = rng.random(n) < spec.outlier_probability
        err += hit[:, None] * spec.outlier_sigma * rng.standard_normal((n, 3))
    arm_n = C @ np.asarray(spec.lever_arm, dtype=float)
    lat, lon, h = _offset_position(truth, arm_n + err)
    v = None
    if spec.velocity_sigma > 0.0:
        v = point_velocity(trajectory, truth, t, spec.lever_arm) + spec.velocity_sigma * rng.standard_normal((n, 3))
    true_sigma = np.sqrt(np.square(spec.sigma_white) + np.square(spec.sigma_gm))
    return GnssRecord(t=t, lat=lat, lon=lon, h=h, v_n=v, error_ned=err,
                      reported_sigma=spec.reported_scale * true_sigma, valid=~spec.outages.inside(t),
                      reported_velocity_sigma=spec.reported_scale * spec.velocity_sigma,
                      reported_scale=spec.reported_scale)


@dataclass
class SpeedLogRecord:
    """Speed-log measurements at t (N,): speed [m/s], the run's scale factor and bias, the
    current c_n (N, 2) [m/s] it measured against, valid (N,)."""
    t: np.ndarray
    speed: np.ndarray
    scale_factor: float
    bias: float
    current: np.ndarray
    valid: np.ndarray


def simulate_speed_log(spec: SpeedLogSpec, trajectory, rng, t_start, t_end, at=None):
    """Speed-log measurements of one run over (t_start, t_end] (see the module docstring)."""
    t, truth, C = at or truth_at_epochs(spec.rate_hz, trajectory, t_start, t_end)
    n = len(t)
    k = spec.scale_factor_sigma * rng.standard_normal()
    b = spec.bias_sigma * rng.standard_normal()
    c = np.tile(np.asarray(spec.current, dtype=float), (n, 1))
    if spec.current_gm_sigma > 0.0:
        c += gauss_markov(rng, n, [spec.current_gm_sigma] * 2, spec.current_gm_tau, 1.0 / spec.rate_hz)
    v_rel = point_velocity(trajectory, truth, t, spec.lever_arm)
    v_rel[:, :2] -= c
    u_x = np.einsum("ki,ki->k", C[:, :, 0], v_rel)  # (C_bn^T v)_x
    speed = (1.0 + k) * u_x + b + spec.sigma * rng.standard_normal(n)
    return SpeedLogRecord(t=t, speed=speed, scale_factor=k, bias=b, current=c,
                          valid=~spec.outages.inside(t))


@dataclass
class DvlRecord:
    """DVL bottom-track measurements at t (N,): v_b (N, 3) [m/s], the run's scale factor and
    misalignment (3,) [rad], valid (N,) (False without bottom lock)."""
    t: np.ndarray
    v_b: np.ndarray
    scale_factor: float
    misalignment: np.ndarray
    valid: np.ndarray


def simulate_dvl(spec: DvlSpec, trajectory, rng, t_start, t_end, at=None):
    """DVL measurements of one run over (t_start, t_end] (see the module docstring)."""
    t, truth, C = at or truth_at_epochs(spec.rate_hz, trajectory, t_start, t_end)
    n = len(t)
    k = spec.scale_factor_sigma * rng.standard_normal()
    mu = spec.misalignment_sigma * rng.standard_normal(3)
    v_b = np.einsum("kji,kj->ki", C, point_velocity(trajectory, truth, t, spec.lever_arm))
    v_b = (1.0 + k) * (v_b - v_b @ skew(mu).T) + spec.sigma * rng.standard_normal((n, 3))
    return DvlRecord(t=t, v_b=v_b, scale_factor=k, misalignment=mu, valid=~spec.outages.inside(t))
