"""Alignment as estimation: the coarse alignment's error covariance and the fine-alignment filter.

Conventions as in ``insbench.estimation.errormodel`` (phi-angle, errors computed minus
true).  The coarse methods themselves are in ``insbench.ins.coarse``.

**Coarse, stationary (analytic levelling and gyrocompassing).**  Linearising TRIAD on
the window's mean specific force and angular rate, the averaged accelerometer error
e_a (resolved in n) and gyro error e_g leave

    phi_N =  e_a,E / g,    phi_E = -e_a,N / g,
    phi_D =  e_g,E / (Omega cos L) - tan(L) e_a,E / g,

the equilibrium at which the computed frame sees neither a horizontal specific force
nor an east Earth-rate component.  With white noise the averaged errors carry
N^2 / T_c on top of the bias variance (``coarse_covariance``): ARW 0.0011 deg/sqrt(h)
over 300 s gives sigma(phi_D) ~ 3e-4 rad, far inside the small-angle range of the
fine filter.

**Coarse, moving (inertial-frame alignment).**  Its accuracy is that of gyrocompassing
plus the reference-velocity noise over the window (sigma_v / (g T_c) in tilt); the fine
filter starts from ``moving_tilt_sigma`` and ``moving_heading_sigma``.

**Fine alignment.**  An error-state Kalman filter on ``errormodel`` (the
``filters.ErrorStateKF``: predict with the exact Phi, Q_d of ``covariance``, filterpy's
update), measurements (``measurements``) at a fixed interval: zero velocity when stationary, or the
reference velocity (and position) when moving, as v_INS - v_ref (horizontal: the
vertical channel is held).  Closed loop: after every update the attitude, velocity
and position estimates are fed back to the strapdown and those states reset; the
sensor states stay estimated but uncorrected unless ``feedback_biases``.

Design choice (stated once): F, Q, H and R are evaluated along the *true*
trajectory, so the filter covariance and gain sequence are the same for every
Monte-Carlo run and equal the covariance analysis; only the state update differs
per run.  Evaluating them along each run's estimate would change them by terms of
the order of the errors (1e-4 relative), which the Monte-Carlo then leaves out.

Why one hour by default: the gyrocompass heading noise falls as
ARW / (Omega cos L sqrt(T)); at the paper's spec it reaches the bias-limited
equilibrium term eps_E / (Omega cos L) (~9e-5 rad) after about an hour, so a longer
alignment buys little.
"""

from dataclasses import dataclass

import numpy as np

from insbench import earth
from insbench.earth import OMEGA_IE
from insbench.estimation import closed_loop, covariance, errormodel, filters, measurements
from insbench.ins import strapdown
from insbench.sensors.imu_errors import ImuSpec


@dataclass(frozen=True)
class AlignmentConfig:
    """Alignment settings (SI).  ``duration`` counts from t = 0 and includes ``coarse``."""
    duration: float = 3600.0
    coarse: float = 300.0
    interval: float = 1.0  # measurement interval [s]
    velocity_sigma: float = 0.01  # [m/s] zero-velocity or reference velocity noise
    position_sigma: float = 0.0  # [m]; 0: no position measurement
    method: str = "analytic"  # coarse method: "analytic" (stationary) or "inertial"
    feedback_biases: bool = False
    moving_tilt_sigma: float = 1e-3  # [rad] P0 of the fine filter after inertial coarse
    moving_heading_sigma: float = 1e-2  # [rad]
    filter_states: tuple = ("b_g",)  # sensor blocks the filter estimates; None: all of the spec's
    #: [rad] added to every run's coarse heading (a study of a gross initial heading error,
    #: e.g. a filter comparison); the fine filter's initial heading variance grows by its square
    heading_offset: float = 0.0

    def __post_init__(self):
        if not 0 < self.coarse < self.duration:
            raise ValueError("alignment: need 0 < coarse < duration")
        if self.interval <= 0 or self.velocity_sigma <= 0 or self.position_sigma < 0:
            raise ValueError("alignment: interval and velocity_sigma must be > 0, position_sigma >= 0")
        if self.method not in ("analytic", "inertial"):
            raise ValueError(f"alignment: unknown coarse method {self.method!r}")

    @property
    def n_updates(self):
        return int(round((self.duration - self.coarse) / self.interval))


# ------------------------------------------------------------------ coarse: its covariance

def coarse_sensitivity(lat):
    """A (3, 6): phi = A [e_a (n, 3); e_g (n, 3)] for the analytic coarse alignment."""
    g = earth.gravity(lat, 0.0)
    A = np.zeros((3, 6))
    A[0, 1] = 1.0 / g
    A[1, 0] = -1.0 / g
    A[2, 4] = 1.0 / (OMEGA_IE * np.cos(lat))
    A[2, 1] = -np.tan(lat) / g
    return A


def coarse_covariance(layout: errormodel.StateLayout, spec: ImuSpec, lat, C_bn, window, lon=0.0):
    """Error covariance after the analytic coarse alignment, with its sensor cross-covariances.

    Sensor errors averaged over the window: biases and Gauss-Markov states (taken as
    constant over the window) plus white noise N^2 / window.  Scale factors and
    misalignments are neglected in the coarse map (their effect at rest is the
    corresponding tiny bias).  The gravity field's residual at the site (lat, lon) [rad]
    acts as an accelerometer error (``errormodel``).
    """
    P = covariance.initial_covariance(layout, spec)
    A = coarse_sensitivity(lat)
    n = layout.n
    # M maps the state vector to the averaged sensor errors in n: [e_a; e_g]
    M = np.zeros((6, n))
    for block, rows in (("b_a", slice(0, 3)), ("gm_a", slice(0, 3)),
                        ("b_g", slice(3, 6)), ("gm_g", slice(3, 6))):
        if block in layout:
            M[rows, layout[block]] = C_bn
    # the gravity residual acts as the accelerometer error -delta_g_n (``errormodel``): the
    # levelling absorbs the field where the ship aligns
    M[:3] -= layout.gravity_outputs()
    if errormodel.GRAVITY_FIELD in layout:
        M[:3, layout[errormodel.GRAVITY_FIELD]] = -spec.gravity.deterministic(lat, lon).T
    W = np.zeros((6, 6))
    W[:3, :3] = C_bn @ np.diag(spec.accel.noise ** 2 / window) @ C_bn.T
    W[3:, 3:] = C_bn @ np.diag(spec.gyro.noise ** 2 / window) @ C_bn.T
    AM = A @ M
    P[errormodel.ATT, errormodel.ATT] = AM @ P @ AM.T + A @ W @ A.T
    P[errormodel.ATT, errormodel.N_NAV:] = (AM @ P)[:, errormodel.N_NAV:]
    P[errormodel.N_NAV:, errormodel.ATT] = P[errormodel.ATT, errormodel.N_NAV:].T
    return P


# ------------------------------------------------------------------ fine: the filter model

def measurement_models(layout: errormodel.StateLayout, config: AlignmentConfig, lat, h):
    """The fine alignment's aids in ``layout``: the reference (or zero) velocity, and the
    reference position if ``config.position_sigma`` > 0 (linearised at lat [rad], h [m])."""
    models = [measurements.ReferenceVelocity(layout, config.velocity_sigma)]
    if config.position_sigma > 0:
        models.append(measurements.ReferencePosition(layout, config.position_sigma, lat, h))
    return models


def filter_layout(layout: errormodel.StateLayout, config: AlignmentConfig):
    """The filter's own state layout (navigation + the sensor blocks it estimates) and the
    indices of its states in the full error state."""
    keep = [b for b in layout.blocks if b[0] not in errormodel.TRUTH_ONLY_BLOCKS and (
        config.filter_states is None or b[0] in config.filter_states)]
    blocks, idx, start = [], list(range(errormodel.N_NAV)), errormodel.N_NAV
    for name, s0, size in keep:
        blocks.append((name, start, size))
        idx += list(range(s0, s0 + size))
        start += size
    return errormodel.StateLayout(tuple(blocks), start), np.array(idx)


@dataclass
class FilterSequence:
    """The shared covariance/gain sequence of the fine alignment (see the module docstring).

    Update j happens at t[j].  The filter's own model (``layout_f``, states ``idx`` of
    the full error state): Phi[j] and Qd[j] (n_f, n_f) propagate from t[j] - interval to
    t[j], K[j] (n_f, m) is the gain, S[j] (m, m) the innovation covariance, P_f[j] the filter's covariance
    after update j, H (m, n_f), R the measurement model.  P_true[j] (n, n) is the
    covariance of the INS's actual errors after update j and its feedback (navigation
    errors and the true sensor errors), from the closed loop below; it equals the
    filter's covariance when the filter models every error state.
    """
    t: np.ndarray
    Phi: np.ndarray
    Qd: np.ndarray
    K: np.ndarray
    S: np.ndarray
    P_f: np.ndarray
    P_true: np.ndarray
    H: np.ndarray
    R: np.ndarray
    layout_f: errormodel.StateLayout
    idx: np.ndarray
    fed_back: np.ndarray  # (n_f,) bool: the filter states fed back and reset after each update
    Pz_end: np.ndarray = None  # (n + n_f, n + n_f) the closed loop's joint covariance at the end
    P_f_end: np.ndarray = None  # (n_f, n_f) the filter's own covariance at the end

    @property
    def P_end(self):
        """Covariance of the INS errors when free navigation starts."""
        return self.P_true[-1]

    @property
    def attitude_sigma(self):
        """(J, 3) the filter's own 1-sigma phi_N, phi_E, phi_D [rad] after each update."""
        return np.sqrt(np.einsum("jii->ji", self.P_f[:, errormodel.ATT, errormodel.ATT]))

    @property
    def true_attitude_sigma(self):
        """(J, 3) the 1-sigma of the INS's true attitude errors [rad] after each update (the
        closed-loop covariance: what the runs scatter by, where the filter leaves errors out)."""
        return np.sqrt(np.einsum("jii->ji", self.P_true[:, errormodel.ATT, errormodel.ATT]))


def filter_sequence(trajectory, layout, spec, P0, config: AlignmentConfig,
                    vertical=strapdown.HOLD, tuning=filters.Tuning(), shares=None, on_step=None,
                    table=None):
    """The fine alignment's filter (``filters.ErrorStateKF``) over the whole phase: its gains,
    innovation covariances and covariance, and the closed-loop covariance of the INS's true
    errors alongside.

    Parameters
    ----------
    trajectory : truth.trajectory.Trajectory
    layout : errormodel.StateLayout
        The full error state (every sensor error of ``spec``).
    spec : sensors.imu_errors.ImuSpec
    P0 : (n, n) array
        Covariance of the full error state at the start of fine alignment.
    config : AlignmentConfig
    vertical : ins.strapdown.VerticalChannel
    tuning : filters.Tuning
        The filter's Q_d and R scales against the truth's (the true errors keep the truth's).
    shares, on_step : optional
        For an error budget (``estimation.budget``): ``shares``, specs whose noise adds up to
        ``spec``'s, are discretised apart (``covariance.discretise``; the truth's Q_d is
        their sum) and ``on_step(A, Qd_shares, M, N)`` is called after each update with the
        joint transition of the truth and the filter, the shares' Q_d (S, n, n) and the
        update's map z+ = M z- + N v (``closed_loop.ClosedLoop``).
    table : truth.turntable.Schedule, optional
        The IMU's turntable (its errors resolved through it, ``errormodel.KinematicsStream``).

    Returns
    -------
    FilterSequence
    """
    n_up = config.n_updates
    layout_f, idx = filter_layout(layout, config)
    fed_back = filters.fed_back_mask(layout_f, ("b_g", "b_a") if config.feedback_biases else ())
    H, R = measurements.stacked(measurement_models(layout_f, config, trajectory.lat0, trajectory.h0))
    R_f = tuning.R(R)
    loop = closed_loop.ClosedLoop(layout_f, idx, fed_back, P0=np.array(P0, dtype=float))
    kf = loop.kf
    out = {k: [] for k in ("Phi", "Qd", "K", "S", "P_f", "P_true")}
    for k, kin, Phi, Qd, index in covariance.steps(trajectory, layout, spec, n_up,
                                                   config.interval, config.coarse, vertical,
                                                   shares=shares, table=table):
        Qd_shares, Qd = (None, Qd) if shares is None else (Qd, Qd.sum(axis=0))
        Phi_f = Phi[:, idx][:, :, idx]  # the filter's, per distinct step
        Qd_f = tuning.Qd(Qd[:, idx][:, :, idx])
        for j in range(len(kin)):
            loop.predict(Phi[index[j]], Qd[index[j]], Phi_f[index[j]], Qd_f[index[j]])
            loop.update(H, R, R_f)  # the gain sequence does not depend on z
            if on_step is not None:
                on_step(loop.A, Qd_shares[:, index[j]], loop.M, loop.N)
            out["Phi"].append(Phi_f[index[j]])  # views, stacked once at the end
            out["Qd"].append(Qd_f[index[j]])
            for name, value in (("K", kf.K), ("S", kf.S), ("P_f", kf.P), ("P_true", loop.P_true)):
                out[name].append(np.array(value))
    t = config.coarse + config.interval * np.arange(1, n_up + 1)
    return FilterSequence(t=t, H=H, R=R, layout_f=layout_f, idx=idx, fed_back=fed_back,
                          Pz_end=loop.Pz, P_f_end=np.array(kf.P),
                          **{k: np.array(v) for k, v in out.items()})


def initial_covariance(layout, spec, trajectory, config: AlignmentConfig):
    """Covariance at the start of fine alignment (after the coarse one)."""
    if config.method == "analytic":
        P = coarse_covariance(layout, spec, trajectory.lat0, trajectory.C_bn0, config.coarse,
                              trajectory.lon0)
        if config.heading_offset:
            P[errormodel.PHID, errormodel.PHID] += config.heading_offset**2
        return P
    P = covariance.initial_covariance(layout, spec)
    P[errormodel.PHIN, errormodel.PHIN] = P[errormodel.PHIE, errormodel.PHIE] = config.moving_tilt_sigma**2
    P[errormodel.PHID, errormodel.PHID] = config.moving_heading_sigma**2 + config.heading_offset**2
    return P
