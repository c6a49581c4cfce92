"""Linear covariance analysis of the navigation errors along a true trajectory.

The error state of ``insbench.estimation.errormodel`` obeys x' = F(t) x + w, E[w w^T] = Q(t) delta.
Over each step of length dt, F and Q are replaced by their means over the step
(``errormodel.KinematicsStream``) and discretised exactly (Van Loan 1978):

    expm([[-F, Q], [0, F^T]] dt) = [[., B12], [0, B22]],   Phi = B22^T,   Q_d = Phi B12,

then P_k+1 = Phi P_k Phi^T + Q_d.  Consecutive steps with identical (F, Q) (a stationary
leg) share one exponential.  P is symmetrised every step and checked for positive
semi-definiteness every hour and at the end (``check_psd``: each state scaled by the
largest variance its arithmetic has carried, so that round-off on a state the analysis
knows exactly is not mistaken for a loss); a failure raises :class:`NumericalHealthError`
with the time and the state.
"""

from dataclasses import dataclass, field

import numpy as np
import scipy.linalg
from numba import njit

from insbench.errors import NumericalFailure
from insbench import earth
from insbench.analysis import metrics
from insbench.earth import OMEGA_IE
from insbench.estimation import errormodel
from insbench.ins import strapdown
from insbench.sensors.imu_errors import ImuSpec
from insbench.timing import whole


class NumericalHealthError(NumericalFailure, RuntimeError):
    """The covariance (or a state) became non-finite or lost positive semi-definiteness."""


def van_loan(F, Q, dt):
    """Exact discretisation of x' = F x + w, E[w w^T] = Q delta, over dt.

    F, Q: (..., n, n).  Returns (Phi, Q_d), each (..., n, n).
    """
    F = np.asarray(F, dtype=float)
    n = F.shape[-1]
    M = np.zeros(F.shape[:-2] + (2 * n, 2 * n))
    M[..., :n, :n] = -F
    M[..., :n, n:] = Q
    M[..., n:, n:] = np.swapaxes(F, -1, -2)
    E = scipy.linalg.expm(M * dt)
    Phi = np.swapaxes(E[..., n:, n:], -1, -2)
    Qd = Phi @ E[..., :n, n:]
    return Phi, 0.5 * (Qd + np.swapaxes(Qd, -1, -2))


def van_loan_blocks(F, Q, dt, driven):
    """``van_loan`` for a system whose states outside ``driven`` are noise-free constants.

    Phi = expm(F dt) in full; Q_d is non-zero only on the ``driven`` block, where it
    depends only on that block of F and Q (the constants act as inputs), so the
    2n x 2n Van Loan exponential shrinks to 2m x 2m.  Exactly ``van_loan``'s result.
    """
    Phi = scipy.linalg.expm(F * dt)
    ix = np.ix_(driven, driven)
    _, Qd_driven = van_loan(F[(slice(None),) + ix], Q[(slice(None),) + ix], dt)
    Qd = np.zeros_like(F)
    Qd[(slice(None),) + ix] = Qd_driven
    return Phi, Qd


def taylor(F, Q, dt):
    """A navigation filter's discretisation of x' = F x + w over a short dt [s]:
    Phi = I + F dt + (F dt)^2 / 2, Q_d = (Phi Q Phi^T + Q) dt / 2 (trapezoid), F, Q
    (..., n, n) (``taylor_into`` per step).  Against ``van_loan``, for the 1 s steps of aided navigation the neglected
    (F dt)^3 / 6 is of order (g / R) dt^2 / 6 ~ 3e-7 of the Schuler coupling per step (its
    eigenvalues off the unit circle by (omega_s dt)^4 / 8 ~ 3e-13 per step): what a real
    ES-KF does (KF-GINS, PSINS), and far below what aiding corrects."""
    F = np.asarray(F, dtype=float)
    n = F.shape[-1]
    Fs = np.ascontiguousarray(F.reshape(-1, n, n))
    Qs = np.ascontiguousarray(np.broadcast_to(Q, F.shape).reshape(-1, n, n))
    Phi, Qd = np.empty_like(Fs), np.empty_like(Fs)
    _taylor_steps(Fs, Qs, float(dt), Phi, Qd)
    return Phi.reshape(F.shape), Qd.reshape(F.shape)


@njit(cache=True, nogil=True)
def taylor_into(F, Q, dt, Phi, Qd):
    """Phi, Qd (n, n) <- ``taylor``'s discretisation of one step's F, Q (n, n) over dt [s]
    (Q_d symmetrised: (Q_d + Q_d^T) / 2)."""
    n = F.shape[0]
    Fdt = F * dt
    Phi[:, :] = Fdt + 0.5 * (Fdt @ Fdt)
    for i in range(n):
        Phi[i, i] += 1.0
    A = 0.5 * dt * (Phi @ Q @ Phi.T + Q)
    for i in range(n):
        for j in range(n):
            Qd[i, j] = 0.5 * (A[i, j] + A[j, i])


@njit(cache=True, nogil=True)
def _taylor_steps(F, Q, dt, Phi, Qd):
    for k in range(F.shape[0]):
        taylor_into(F[k], Q[k], dt, Phi[k], Qd[k])


#: how a step is discretised: exactly (the truth, the alignment filter) or as a filter does
DISCRETISATIONS = ("van_loan", "taylor")


def discretise(layout, kin, spec, vertical=strapdown.HOLD, method="van_loan", shares=None):
    """Phi and Q_d of every step of ``kin`` (``errormodel.Kinematics``), by ``method``
    (``van_loan_blocks`` or ``taylor``).

    Consecutive steps with identical kinematics share one discretisation.  Returns
    (Phi, Qd, index): step k uses Phi[index[k]], Qd[index[k]].  With ``shares`` (a list of
    S ImuSpec, parts of ``spec``'s noise; "van_loan" only), Qd is (S, ., n, n): each part's
    exact discretisation on ``spec``'s F (Q_d is linear in Q: the parts add up to the whole).
    """
    if len(kin) == 1:  # one step (a filter linearising at its estimate): nothing to share
        index, u = np.zeros(1, dtype=np.int64), kin
    else:
        first, index = kin.distinct()
        u = kin.take(first)
    F = errormodel.system_matrices(layout, u, spec, vertical)
    if shares is not None:
        return (np.ascontiguousarray(scipy.linalg.expm(F * kin.step)),
                _shares(layout, u, F, shares, vertical, kin.step), index)
    Q = errormodel.process_noise(layout, u, spec, vertical)
    if method == "van_loan":
        Phi, Qd = van_loan_blocks(F, Q, kin.step, layout.driven)
    elif method == "taylor":
        Phi, Qd = taylor(F, Q, kin.step)
    else:
        raise ValueError(f"discretise: unknown method {method!r} (one of {DISCRETISATIONS})")
    return np.ascontiguousarray(Phi), Qd, index


def _shares(layout, u, F, shares, vertical, dt):
    """(S, N, n, n): the exact Q_d of each spec in ``shares`` on the steps' F (the driven
    block's Van Loan, as ``van_loan_blocks``; zero for a part without noise)."""
    ix = (slice(None),) + np.ix_(layout.driven, layout.driven)
    Qd = np.zeros((len(shares),) + F.shape)
    for s, part in enumerate(shares):
        Q = errormodel.process_noise(layout, u, part, vertical)
        if np.any(Q):
            Qd[s][ix] = van_loan(F[ix], Q[ix], dt)[1]
    return Qd


#: the per-step record of the propagation: the position block of P (row-major, 9), then the
#: variances of the velocity and attitude errors (3 each)
R_POS0, R_VAR0, N_REC = 0, 9, 15
R_POS, R_VEL, R_ATT = slice(R_POS0, R_VAR0), slice(R_VAR0, R_VAR0 + 3), slice(R_VAR0 + 3, N_REC)


@njit(cache=True)
def propagate_recorded(P, Phi, Qd, index, rec, full_steps, full_out, k_full, scale, full_scale):
    """P <- Phi P Phi^T + Qd for each step; rec[k] = (the position block of P, the variances
    of the velocity and attitude errors) after step k (``R_POS``, ``R_VEL``, ``R_ATT``); P after
    the steps ``full_steps`` into ``full_out[k_full ...]`` and ``scale`` then into ``full_scale``.

    ``scale`` (n,) is raised to each state's round-off scale of every step,
    ((|Phi| sigma)_i)^2 + Qd_ii with sigma the standard deviations before it: a bound on the
    magnitude of the terms summed into row i of Phi P Phi^T (|P_kl| <= sigma_k sigma_l), so the
    rounding error of P_ij is at most about 2 n eps sqrt(scale_i scale_j) per step, however much
    the terms cancel (``check_psd``).
    """
    n = P.shape[0]
    AP = np.empty((n, n))
    APA = np.empty((n, n))
    sigma = np.empty(n)
    for k in range(index.shape[0]):
        A = Phi[index[k]]
        for i in range(n):
            sigma[i] = np.sqrt(max(P[i, i], 0.0))
        for i in range(n):
            m = 0.0
            for j in range(n):
                m += abs(A[i, j]) * sigma[j]
            m = m * m + Qd[index[k], i, i]
            if m > scale[i]:
                scale[i] = m
        np.dot(A, P, AP)
        np.dot(AP, A.T, APA)
        Q = Qd[index[k]]
        for i in range(n):
            for j in range(i, n):
                x = 0.5 * (APA[i, j] + APA[j, i]) + Q[i, j]
                P[i, j] = x
                P[j, i] = x
        for i in range(3):
            for j in range(3):
                rec[k, R_POS0 + 3 * i + j] = P[errormodel.DLAT + i, errormodel.DLAT + j]
        for i in range(6):
            rec[k, R_VAR0 + i] = P[errormodel.DVN + i, errormodel.DVN + i]
        while k_full < full_steps.shape[0] and full_steps[k_full] == k + 1:
            full_out[k_full] = P
            full_scale[k_full] = scale
            k_full += 1
    return k_full


def record_row(P):
    d = np.diag(P)
    return np.concatenate([P[errormodel.POS, errormodel.POS].ravel(), d[errormodel.VEL],
                           d[errormodel.ATT]])


def check_psd(P, t, names, scale=None, steps=0):
    """Raise NumericalHealthError unless P is finite and positive semi-definite to round-off.

    Each state i is scaled by s_i = max(scale_i, P_ii), the largest variance its arithmetic
    has carried (``propagate_recorded``'s ``scale``; P's own diagonal when not given), and the
    smallest eigenvalue of P_ij / sqrt(s_i s_j) must be above -tol, with
    tol = 1e-9 + 2 n^2 eps ``steps`` the first-order bound on what ``steps`` propagation
    steps of round-off (2 n eps sqrt(s_i s_j) per entry and step) can move an eigenvalue of
    the scaled n x n matrix (Weyl).  Scaled this way, a rank-deficient covariance (states
    known exactly, as with a single error source) passes at round-off while a real loss,
    a variance gone negative or a correlation beyond 1 by more than rounding, does not.  A
    state with s_i = 0 (never any variance) must have a zero row.
    """
    P = np.asarray(P, dtype=float)
    if not np.all(np.isfinite(P)):
        bad = np.argwhere(~np.isfinite(P))[0]
        raise NumericalHealthError(f"covariance not finite at t = {t:.1f} s (state {names[bad[0]]})")
    n = P.shape[0]
    diag = np.diag(P)
    s = diag.copy() if scale is None else np.maximum(scale, diag)
    live = s > 0.0
    dead = np.flatnonzero(~live)
    if dead.size and np.any(P[dead]):
        i = dead[int(np.argmax(np.abs(P[dead]).max(axis=1)))]
        j = int(np.argmax(np.abs(P[i])))
        what = (f"variance {P[i, i]:.3g}" if P[i, i] != 0.0
                else f"zero variance but a covariance with {names[j]}")
        raise NumericalHealthError(
            f"covariance lost positive semi-definiteness at t = {t:.1f} s: state {names[i]} "
            f"has {what}")
    if not live.any():
        return
    d = np.sqrt(s[live])
    lam, vec = np.linalg.eigh(P[np.ix_(live, live)] / np.outer(d, d))
    tol = 1e-9 + 2.0 * n * n * np.finfo(float).eps * steps
    if lam[0] < -tol:
        worst = np.asarray(names)[live][int(np.argmax(np.abs(vec[:, 0])))]
        raise NumericalHealthError(
            f"covariance lost positive semi-definiteness at t = {t:.1f} s: smallest eigenvalue "
            f"{lam[0]:.3g} of the covariance scaled by each state's variance (tolerance "
            f"{tol:.1g}, mostly state {worst})")


@dataclass
class CovarianceResult:
    """Covariance history at the step epochs t (N+1,) [s], t[0] = start.

    P_ne: (N+1, 3, 3) position covariance in metres (north, east, down);
    var_v: (N+1, 3) [m^2/s^2]; var_phi: (N+1, 3) [rad^2]; P_full: {t: full P} at the
    requested times (and the end); layout: the state layout.
    """
    t: np.ndarray
    P_ne: np.ndarray
    var_v: np.ndarray
    var_phi: np.ndarray
    layout: errormodel.StateLayout
    P_full: dict = field(default_factory=dict)

    @property
    def sigma(self):
        """Dict of 1-sigma histories: north, east, down [m], v_N.. [m/s], phi_N.. [rad]."""
        s = {k: np.sqrt(self.P_ne[:, i, i]) for i, k in enumerate(("north", "east", "down"))}
        s.update({k: np.sqrt(self.var_v[:, i]) for i, k in enumerate(("v_N", "v_E", "v_D"))})
        s.update({k: np.sqrt(self.var_phi[:, i]) for i, k in enumerate(("phi_N", "phi_E", "phi_D"))})
        s["radial"] = np.sqrt(self.horizontal_ms)  # the RMS radial error
        return s

    @property
    def horizontal_ms(self):
        """E[dN^2 + dE^2] [m^2] at each epoch (the quantity TRMS averages)."""
        return self.P_ne[:, 0, 0] + self.P_ne[:, 1, 1]

    def radial_bound(self, p=0.95):
        """Radius [m] holding probability ``p`` of the horizontal error at each epoch
        (``metrics.radial_bound`` of the north-east covariance: a 2-D bound, not k x RMS)."""
        return metrics.radial_bound_history(self.P_ne, p)

    @property
    def trms_curve(self):
        """TRMS [m] over [t[0], t[k]] at every epoch k (the paper's eq 32 of the covariance)."""
        return metrics.covariance_trms_curve(self.P_ne[:, 0, 0], self.P_ne[:, 1, 1])

    @property
    def trms(self):
        """TRMS [m] over the whole analysis."""
        return float(self.trms_curve[-1])

    @property
    def P_end(self):
        return self.P_full[max(self.P_full)]


def initial_covariance(layout: errormodel.StateLayout, spec: ImuSpec, nav_sigma=None, P_nav=None):
    """Diagonal P0: sensor states from the spec, navigation states from ``nav_sigma`` (9,).

    ``P_nav`` may instead give a full (n, n) covariance whose non-zero entries
    (cross-covariances included) replace those of the diagonal.
    """
    P0 = np.diag(layout.sensor_sigma(spec) ** 2) + layout.gravity_covariance(spec)
    if nav_sigma is not None:
        P0[:errormodel.N_NAV, :errormodel.N_NAV] += np.diag(np.asarray(nav_sigma, dtype=float) ** 2)
    if P_nav is not None:
        P_nav = np.asarray(P_nav, dtype=float)
        m = P_nav.shape[0]
        P0[:m, :m] = np.where(P_nav != 0.0, P_nav, P0[:m, :m])
    return P0


def independent_alignment_sigma(spec: ImuSpec, lat, C_bn0=np.eye(3), h=0.0):
    """Navigation sigmas (9,) of a self-alignment's attitude errors, taken independent of the biases.

    The stationary alignment levels until the accelerometer bias is cancelled (tilt
    sigma = sigma_b_a,horizontal / g) and gyrocompasses until the east gyro bias is
    (heading sigma = sigma_b_g,E / (Omega cos L)) -- the assumption behind the
    paper's eq (48).  Biases are resolved in n at the initial attitude C_bn0.
    """
    def resolved(sigma):
        return np.sqrt(np.diag(C_bn0 @ np.diag(sigma ** 2) @ C_bn0.T))
    s_a = resolved(spec.accel.bias)
    s_g = resolved(spec.gyro.bias)
    g = earth.gravity(lat, h)
    sigma = np.zeros(errormodel.N_NAV)
    sigma[errormodel.PHIN] = s_a[1] / g
    sigma[errormodel.PHIE] = s_a[0] / g
    sigma[errormodel.PHID] = s_g[1] / (OMEGA_IE * np.cos(lat))
    return sigma


def step_count(duration, step):
    return whole(duration, step, "duration", f"covariance steps of {step:g} s")


def steps(trajectory, layout, spec, n_steps, step, t_start=0.0, vertical=strapdown.HOLD,
          sub_dt=0.1, chunk_samples=72_000, method="van_loan", shares=None, table=None):
    """Yield (k, kinematics, Phi, Qd, index) for chunks of steps k .. k + len(kinematics) - 1
    (``discretise`` by ``method``, with its ``shares``); ``table``: the IMU's turntable
    schedule (``errormodel.KinematicsStream``)."""
    kin_stream = errormodel.KinematicsStream(trajectory, step, t_start, sub_dt, table, spec.gravity)
    k = 0
    while k < n_steps:
        kin = kin_stream.next(min(max(1, chunk_samples // kin_stream.m), n_steps - k))
        yield (k, kin) + discretise(layout, kin, spec, vertical, method, shares)
        k += len(kin)


def propagate_errors(trajectory, layout, spec, x0, duration, step=1.0, inputs=None,
                     vertical=strapdown.HOLD, sub_dt=0.1, table=None):
    """Deterministic linear prediction of the error state: x_k+1 = Phi_k (x_k + u_k/2) + u_k/2.

    x0: (n,) or (n, r) for r cases at once; ``inputs`` (N, n[, r]) optional state
    increments injected during each step (a driving-noise realisation, e.g.
    -C_bn times the gyro noise increments for phi); ``table`` the IMU's turntable schedule.
    Returns (t (N+1,), x (N+1, n[, r])).
    """
    n_steps = step_count(duration, step)
    x = np.array(x0, dtype=float)
    out = np.empty((n_steps + 1,) + x.shape)
    out[0] = x
    for k, kin, Phi, _, index in steps(trajectory, layout, spec, n_steps, step, 0.0,
                                       vertical, sub_dt, table=table):
        for j in range(len(kin)):
            if inputs is None:
                x = Phi[index[j]] @ x
            else:
                u = 0.5 * inputs[k + j]
                x = Phi[index[j]] @ (x + u) + u
            out[k + j + 1] = x
    return step * np.arange(n_steps + 1), out


def analyse(trajectory, spec: ImuSpec, duration, step=10.0, P0=None, layout=None,
            vertical=strapdown.HOLD, t_start=0.0, full_at=(),
            chunk_samples=72_000, sub_dt=0.1, check_every=3600.0, table=None):
    """Propagate the error covariance over ``duration`` from ``t_start`` in steps of ``step``.

    Parameters
    ----------
    trajectory : truth.trajectory.Trajectory
        The truth the error dynamics are evaluated along.
    spec : sensors.imu_errors.ImuSpec
    duration, step : float
        [s]; duration a whole number of steps.
    P0 : (n, n) array, optional
        Initial covariance; default the sensor sigmas of ``spec``, zero navigation errors.
    layout : errormodel.StateLayout, optional
        Default: every error term of ``spec``.
    vertical : ins.strapdown.VerticalChannel
    t_start : float
        [s] from t = 0 (a whole number of sub-steps).
    full_at : sequence of float
        Times [s] at which the full P is kept (also at every health check, every
        ``check_every`` seconds, and at the end).
    table : truth.turntable.Schedule, optional
        The IMU on a turntable: the sensor errors resolved through its angles.

    Returns
    -------
    CovarianceResult
        t (N+1,) [s]; P_ne (N+1, 3, 3) [m^2]; var_v (N+1, 3) [m^2/s^2]; var_phi (N+1, 3)
        [rad^2]; the full P at the times kept.
    """
    n_steps = step_count(duration, step)
    layout = layout or errormodel.StateLayout.from_spec(spec)
    P = np.array(initial_covariance(layout, spec) if P0 is None else P0, dtype=float)
    if P.shape != (layout.n, layout.n):
        raise ValueError(f"P0 is {P.shape}, the layout has {layout.n} states")
    names = layout.names
    check_psd(P, t_start, names)
    full_k = sorted({int(round((t - t_start) / step)) for t in full_at} | {n_steps})
    every = max(1, int(round(check_every / step)))
    checks = set(range(every, n_steps + 1, every)) | {n_steps}
    full_k = np.array(sorted(set(full_k) | checks), dtype=np.int64)
    full_out = np.empty((len(full_k), layout.n, layout.n))
    rec = np.empty((n_steps + 1, N_REC))
    rec[0] = record_row(P)
    lat = np.empty(n_steps + 1)
    h = np.empty(n_steps + 1)
    lat[0], h[0] = trajectory.lat0, trajectory.h0
    k_full = 0
    scale = np.diag(P).copy()  # each state's round-off scale so far (``propagate_recorded``)
    full_scale = np.empty((len(full_k), layout.n))
    for k, kin, Phi, Qd, index in steps(trajectory, layout, spec, n_steps, step, t_start,
                                        vertical, sub_dt, chunk_samples, table=table):
        m = len(kin)
        k_full = propagate_recorded(P, Phi, Qd, index, rec[k + 1:k + 1 + m],
                            full_k - k, full_out, k_full, scale, full_scale)
        lat[k + 1:k + 1 + m], h[k + 1:k + 1 + m] = kin.lat, kin.h
    t = t_start + step * np.arange(n_steps + 1)
    P_full = {}
    for kk, Pk, sk in zip(full_k, full_out, full_scale):
        if kk in checks:
            check_psd(Pk, t[kk], names, scale=sk, steps=kk)
        P_full[float(t[kk])] = Pk
    T = errormodel.position_to_metres(lat, h)
    P_pos = rec[:, R_POS].reshape(-1, 3, 3)
    return CovarianceResult(
        t=t, P_ne=T @ P_pos @ np.swapaxes(T, -1, -2), var_v=rec[:, R_VEL], var_phi=rec[:, R_ATT],
        layout=layout, P_full=P_full)
