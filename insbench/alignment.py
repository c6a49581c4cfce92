"""Alignment: coarse (analytic, inertial-frame) and fine (error-state Kalman filter).

Conventions as in ``insbench.errormodel`` (phi-angle, errors computed minus true).

**Coarse, stationary (analytic levelling and gyrocompassing).**  Over a window T_c
the mean specific force f and angular rate w in the body frame give the attitude by
TRIAD: down_b = -f/|f|, east_b = down_b x w / |.|, north_b = east_b x down_b, and
C_bn = [north_b east_b down_b]^T.  Linearising, the averaged accelerometer error
e_a (resolved in n) and gyro error e_g leave

    phi_N =  e_a,E / g,    phi_E = -e_a,N / g,
    phi_D =  e_g,E / (Omega cos L) - tan(L) e_a,E / g,

the equilibrium at which the computed frame sees neither a horizontal specific force
nor an east Earth-rate component.  With white noise the averaged errors carry
N^2 / T_c on top of the bias variance (``coarse_covariance``): ARW 0.0011 deg/sqrt(h)
over 300 s gives sigma(phi_D) ~ 3e-4 rad, far inside the small-angle range of the
fine filter.

**Coarse, moving (inertial-frame alignment).**  With a reference velocity v_n(t)
(and position), the velocity equation integrated in the inertially fixed frames b0
and n0 (the body and navigation frames at the start of the window) reads

    C_b0^n0 alpha(t) = beta(t),   alpha = int C_b^b0 f_b dt,
    beta = C_n^n0 v - v(0) + int C_n^n0 (omega_ie x v - g) dt,

so C_b0^n0 is the rotation that best maps the alpha's onto the beta's (Wahba's problem,
solved by SVD); C_bn at the end of the window is C_n0^n C_b0^n0 C_b^b0.  Gravity turning
with the Earth makes the heading observable, as in gyrocompassing; the accuracy is
that of gyrocompassing plus the reference-velocity noise over the window
(sigma_v / (g T_c) in tilt).  It also works stationary (v = 0).

**Fine alignment.**  An error-state Kalman filter on ``errormodel`` (filterpy's
``KalmanFilter``: predict with the exact Phi, Q_d of ``covariance``, Joseph-form
update), measurements at a fixed interval: zero velocity when stationary, or the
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
from filterpy.kalman import KalmanFilter
from numba import njit

from . import covariance as cov, earth, errormodel as em, strapdown
from .attitude import quat_mult, quat_to_dcm, rotvec_to_quat
from .earth import OMEGA_IE
from .imu_model import ImuSpec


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


# ------------------------------------------------------------------ coarse

def coarse_analytic(f_b, w_b):
    """C_bn from mean specific force f_b [m/s^2] and angular rate w_b [rad/s] (TRIAD)."""
    down = -np.asarray(f_b, dtype=float)
    down = down / np.linalg.norm(down)
    east = np.cross(down, w_b)
    east = east / np.linalg.norm(east)
    north = np.cross(east, down)
    return np.array([north, east, down])


def coarse_sensitivity(lat):
    """A (3, 6): phi = A [e_a (n, 3); e_g (n, 3)] for the analytic coarse alignment."""
    g = earth.gravity(lat, 0.0)
    A = np.zeros((3, 6))
    A[0, 1] = 1.0 / g
    A[1, 0] = -1.0 / g
    A[2, 4] = 1.0 / (OMEGA_IE * np.cos(lat))
    A[2, 1] = -np.tan(lat) / g
    return A


def coarse_covariance(layout: em.StateLayout, spec: ImuSpec, lat, C_bn, window):
    """Error covariance after the analytic coarse alignment, with its sensor cross-covariances.

    Sensor errors averaged over the window: biases and Gauss-Markov states (taken as
    constant over the window) plus white noise N^2 / window.  Scale factors and
    misalignments are neglected in the coarse map (their effect at rest is the
    corresponding tiny bias).
    """
    P = cov.initial_covariance(layout, spec)
    A = coarse_sensitivity(lat)
    n = layout.n
    # M maps the state vector to the averaged sensor errors in n: [e_a; e_g]
    M = np.zeros((6, n))
    for block, rows in (("b_a", slice(0, 3)), ("gm_a", slice(0, 3)),
                        ("b_g", slice(3, 6)), ("gm_g", slice(3, 6))):
        if block in layout:
            M[rows, layout[block]] = C_bn
    W = np.zeros((6, 6))
    W[:3, :3] = C_bn @ np.diag(spec.accel.noise ** 2 / window) @ C_bn.T
    W[3:, 3:] = C_bn @ np.diag(spec.gyro.noise ** 2 / window) @ C_bn.T
    AM = A @ M
    P[em.ATT, em.ATT] = AM @ P @ AM.T + A @ W @ A.T
    P[em.ATT, em.N_NAV:] = (AM @ P)[:, em.N_NAV:]
    P[em.N_NAV:, em.ATT] = P[em.ATT, em.N_NAV:].T
    return P


@njit(cache=True)
def _alpha(dtheta, dv, block):
    """alpha at the end of every block of samples, and q_b0_b at the end (scalar-first)."""
    n = dtheta.shape[0] // block
    out = np.zeros((n, 3))
    q0, q1, q2, q3 = 1.0, 0.0, 0.0, 0.0
    a = np.zeros(3)
    for k in range(n * block):
        # rotate dv into b0 at the sample midpoint (first order in dtheta: sculling-size error)
        hx, hy, hz = 0.5 * dtheta[k, 0], 0.5 * dtheta[k, 1], 0.5 * dtheta[k, 2]
        vx = dv[k, 0] + hy * dv[k, 2] - hz * dv[k, 1]
        vy = dv[k, 1] + hz * dv[k, 0] - hx * dv[k, 2]
        vz = dv[k, 2] + hx * dv[k, 1] - hy * dv[k, 0]
        # C(q) v
        tx = 2.0 * (q2 * vz - q3 * vy)
        ty = 2.0 * (q3 * vx - q1 * vz)
        tz = 2.0 * (q1 * vy - q2 * vx)
        a[0] += vx + q0 * tx + (q2 * tz - q3 * ty)
        a[1] += vy + q0 * ty + (q3 * tx - q1 * tz)
        a[2] += vz + q0 * tz + (q1 * ty - q2 * tx)
        # q <- q (x) q(dtheta)
        x, y, z = dtheta[k, 0], dtheta[k, 1], dtheta[k, 2]
        a2 = x * x + y * y + z * z
        w = 1.0 - a2 / 8.0 + a2 * a2 / 384.0
        s = 0.5 - a2 / 48.0
        x, y, z = s * x, s * y, s * z
        q0, q1, q2, q3 = (q0 * w - q1 * x - q2 * y - q3 * z, q0 * x + q1 * w + q2 * z - q3 * y,
                          q0 * y - q1 * z + q2 * w + q3 * x, q0 * z + q1 * y - q2 * x + q3 * w)
        nq = np.sqrt(q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3)
        q0, q1, q2, q3 = q0 / nq, q1 / nq, q2 / nq, q3 / nq
        if (k + 1) % block == 0:
            out[(k + 1) // block - 1] = a
    return out, np.array([q0, q1, q2, q3])


def coarse_inertial(dtheta, dv, dt, lat, h, v_n, block):
    """Inertial-frame coarse alignment over a window; returns C_bn at its end.

    dtheta, dv: measured increments (n, 3); lat, h, v_n: reference position and
    velocity at the window start and at the end of every ``block`` of samples
    (arrays of n // block + 1).
    """
    alpha, q_b0_b = _alpha(np.ascontiguousarray(dtheta), np.ascontiguousarray(dv), block)
    T = block * dt
    m = alpha.shape[0]
    q_n0_n = np.array([1.0, 0.0, 0.0, 0.0])
    beta = np.zeros((m, 3))
    integral = np.zeros(3)
    C_prev = np.eye(3)
    g = earth.gravity(lat, h)
    for k in range(m):
        w_in = (earth.omega_ie_n(0.5 * (lat[k] + lat[k + 1]))
                + earth.omega_en_n(0.5 * (lat[k] + lat[k + 1]), h[k], 0.5 * (v_n[k] + v_n[k + 1])))
        q_n0_n = quat_mult(q_n0_n, rotvec_to_quat(w_in * T))
        C = quat_to_dcm(q_n0_n)
        term = [np.cross(earth.omega_ie_n(lat[i]), v_n[i]) - np.array([0.0, 0.0, g[i]])
                for i in (k, k + 1)]
        integral += 0.5 * T * (C_prev @ term[0] + C @ term[1])
        beta[k] = C @ v_n[k + 1] - v_n[0] + integral
        C_prev = C
    # Wahba: C_b0^n0 = argmin sum |beta - C alpha|^2
    U, _, Vt = np.linalg.svd(beta.T @ alpha)
    D = np.diag([1.0, 1.0, np.linalg.det(U @ Vt)])
    C_b0n0 = U @ D @ Vt
    return C.T @ C_b0n0 @ quat_to_dcm(q_b0_b)


# ------------------------------------------------------------------ fine: the filter model

def measurement_model(layout: em.StateLayout, config: AlignmentConfig, lat, h):
    """(H, R) of the fine alignment: horizontal velocity [m/s] (and position [m] if set)."""
    H = np.zeros((2, layout.n))
    H[0, em.DVN] = H[1, em.DVE] = 1.0
    r = [config.velocity_sigma**2] * 2
    if config.position_sigma > 0:
        R_N, R_E = earth.radii(lat)
        Hp = np.zeros((2, layout.n))
        Hp[0, em.DLAT] = R_N + h
        Hp[1, em.DLON] = (R_E + h) * np.cos(lat)
        H = np.vstack([H, Hp])
        r += [config.position_sigma**2] * 2
    return H, np.diag(r)


def filter_layout(layout: em.StateLayout, config: AlignmentConfig):
    """The filter's own state layout (navigation + the sensor blocks it estimates) and the
    indices of its states in the full error state."""
    keep = [b for b in layout.blocks if config.filter_states is None or b[0] in config.filter_states]
    blocks, idx, start = [], list(range(em.N_NAV)), em.N_NAV
    for name, s0, size in keep:
        blocks.append((name, start, size))
        idx += list(range(s0, s0 + size))
        start += size
    return em.StateLayout(tuple(blocks), start), np.array(idx)


@dataclass
class FilterSequence:
    """The shared covariance/gain sequence of the fine alignment (see the module docstring).

    Update j happens at t[j].  The filter's own model (``layout_f``, states ``idx`` of
    the full error state): Phi[j] propagates from t[j] - interval to t[j], K[j] (n_f, m)
    is the gain, S[j] (m, m) the innovation covariance, P_f[j] the filter's covariance
    after update j, H (m, n_f), R the measurement model.  P_true[j] (n, n) is the
    covariance of the INS's actual errors after update j and its feedback (navigation
    errors and the true sensor errors), from the closed loop below; it equals the
    filter's covariance when the filter models every error state.
    """
    t: np.ndarray
    Phi: np.ndarray
    K: np.ndarray
    S: np.ndarray
    P_f: np.ndarray
    P_true: np.ndarray
    H: np.ndarray
    R: np.ndarray
    layout_f: em.StateLayout
    idx: np.ndarray

    @property
    def P_end(self):
        """Covariance of the INS errors when free navigation starts."""
        return self.P_true[-1]


def _closed_loop_maps(n, idx, K, H_f, fed_back):
    """(M, N): z+ = M z- + N v for z = [INS errors y (n); filter state x_hat (n_f)].

    x_hat+ = x_hat- + K (H y- + v - H_f x_hat-); the fed-back filter states are
    subtracted from the INS errors they estimate and reset to zero.
    """
    n_f = len(idx)
    H = np.zeros((H_f.shape[0], n))
    H[:, idx] = H_f
    X = np.hstack([K @ H, np.eye(n_f) - K @ H_f])  # x_hat+ before reset, as a map of z-
    T = np.zeros((n, n_f))  # fed-back filter state -> INS error slot
    T[idx[fed_back], np.flatnonzero(fed_back)] = 1.0
    Z = np.diag((~fed_back).astype(float))
    M = np.vstack([np.hstack([np.eye(n), np.zeros((n, n_f))]) - T @ X, Z @ X])
    N = np.vstack([-T @ K, Z @ K])
    return M, N


def filter_sequence(trajectory, layout, spec, P0, config: AlignmentConfig,
                    vert_mode=strapdown.VERT_HOLD, tau_v=100.0):
    """Run filterpy's KalmanFilter over the fine alignment (gains, innovations, its covariance)
    and the closed-loop covariance of the INS's true errors alongside.

    P0: covariance of the full error state at the start of fine alignment.
    """
    n_up, n = config.n_updates, layout.n
    layout_f, idx = filter_layout(layout, config)
    n_f = layout_f.n
    fed_back = np.zeros(n_f, dtype=bool)
    fed_back[:em.N_NAV] = True
    if config.feedback_biases:
        for name in ("b_g", "b_a"):
            if name in layout_f:
                fed_back[layout_f[name]] = True
    H_full, R = measurement_model(layout, config, trajectory.lat0, trajectory.h0)
    H = H_full[:, idx]
    kf = KalmanFilter(dim_x=n_f, dim_z=H.shape[0])
    kf.x = np.zeros((n_f, 1))
    kf.P = np.array(P0, dtype=float)[np.ix_(idx, idx)]
    Pz = np.zeros((n + n_f, n + n_f))
    Pz[:n, :n] = P0
    out = {k: [] for k in ("Phi", "K", "S", "P_f", "P_true")}
    z0 = np.zeros((H.shape[0], 1))  # the gain sequence does not depend on z
    ix = np.ix_(idx, idx)
    for k, kin, Phi, Qd, index in cov.steps(trajectory, layout, spec, n_up, config.interval,
                                            config.coarse, vert_mode, tau_v):
        for j in range(len(kin)):
            F, Q = Phi[index[j]], Qd[index[j]]
            kf.F, kf.Q = F[ix], Q[ix]
            kf.predict()
            kf.update(z0, R=R, H=H)
            A = np.zeros_like(Pz)
            A[:n, :n] = F
            A[n:, n:] = kf.F
            Pz = A @ Pz @ A.T
            Pz[:n, :n] += Q
            M, Nv = _closed_loop_maps(n, idx, kf.K, H, fed_back)
            Pz = M @ Pz @ M.T + Nv @ R @ Nv.T
            Pz = 0.5 * (Pz + Pz.T)
            for name, value in (("Phi", kf.F), ("K", kf.K), ("S", kf.S), ("P_f", kf.P),
                                ("P_true", Pz[:n, :n])):
                out[name].append(np.array(value))
    t = config.coarse + config.interval * np.arange(1, n_up + 1)
    return FilterSequence(t=t, H=H, R=R, layout_f=layout_f, idx=idx,
                          **{k: np.array(v) for k, v in out.items()})


def initial_covariance(layout, spec, trajectory, config: AlignmentConfig):
    """Covariance at the start of fine alignment (after the coarse one)."""
    if config.method == "analytic":
        return coarse_covariance(layout, spec, trajectory.lat0, trajectory.C_bn0, config.coarse)
    P = cov.initial_covariance(layout, spec)
    P[em.PHIN, em.PHIN] = P[em.PHIE, em.PHIE] = config.moving_tilt_sigma**2
    P[em.PHID, em.PHID] = config.moving_heading_sigma**2
    return P
