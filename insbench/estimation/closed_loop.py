"""The closed-loop covariance of an error-state filter and the INS it corrects, along the truth.

The joint state is z = [y; x_hat]: y (n) the INS's true errors in the full error state of
``errormodel`` (every error of the IMU spec), x_hat (n_f) the filter's estimate in its own
layout (states ``idx`` of y).  Over an interval both propagate with their own transition
matrices (the filter's may leave states out), y driven by the true process noise:

    z <- A z + w,  A = diag(Phi, Phi_f),  E[w w^T] = diag(Q_d, 0).

An update with (H_f, R) and the gain K of the filter's own covariance, then the feedback
(the fed-back estimates subtracted from the INS errors they estimate and reset), is the
linear map z <- M z + N v (``joint_update``).  An interval without a measurement still feeds back
(K = 0: the predicted estimate of the fed-back states).  When the filter models every
error of the truth, y's covariance equals the filter's own; when it leaves some out, y's
covariance is what the Monte-Carlo sees and the filter's is what it believes.
"""

import numpy as np
from numba import njit

from insbench.estimation import filters


def feedback_maps(n, idx, fed_back):
    """(M0, B): the parts of the update's map that do not change from step to step.

    With z = [y (n); x_hat (n_f)] the filter's update is x_hat+ = x_hat- + K (H y- + v -
    H_f x_hat-); then each fed-back estimate is subtracted from the INS error it estimates
    and reset, the others kept.  B ((n + n_f), n_f) takes a filter-state vector to where it
    goes: -1 at the fed-back state's INS slot, +1 at a kept state's own slot; M0 = E + B J
    (E keeps y, J = [0, I] takes x_hat), the map with K = 0.
    """
    n_f = len(idx)
    fed_back = np.asarray(fed_back, dtype=bool)
    B = np.zeros((n + n_f, n_f))
    B[np.asarray(idx)[fed_back], np.flatnonzero(fed_back)] = -1.0
    B[n + np.flatnonzero(~fed_back), np.flatnonzero(~fed_back)] = 1.0
    M0 = np.zeros((n + n_f, n + n_f))
    M0[:n, :n] = np.eye(n)
    M0[:, n:] += B
    return M0, B


@njit(cache=True, nogil=True)
def joint_predict(Pz, F, F_f, Q):
    """Pz <- A Pz A^T + diag(Q, 0) in place with A = diag(F, F_f) (F, Q (n, n), F_f (n_f, n_f)),
    block by block: no product with A's zero blocks."""
    n = F.shape[0]
    Y = np.ascontiguousarray(Pz[:n, :n])
    C = np.ascontiguousarray(Pz[:n, n:])
    X = np.ascontiguousarray(Pz[n:, n:])
    Pz[:n, :n] = F @ Y @ F.T + Q
    C = F @ C @ F_f.T
    Pz[:n, n:] = C
    Pz[n:, :n] = C.T
    Pz[n:, n:] = F_f @ X @ F_f.T


@njit(cache=True, nogil=True)
def joint_update(Pz, M0, B, idx, K, H_f, R, M, N):
    """An update with the gain K (n_f, m) of (H_f (m, n_f), R (m, m)) and the feedback, on Pz
    in place: Pz <- M Pz M^T + N R N^T, symmetrised, with the map z+ = M z- + N v written into
    M (n + n_f, n + n_f) and N (n + n_f, m) (outputs, not returned: a kernel that returns
    new arrays calls back into Python to box them, and a signal landing there is raised as a
    SystemError instead of the KeyboardInterrupt a run handles).

    For z = [INS errors y (n); filter state x_hat (n_f)], x_hat+ = J z- + K Hz z- + K v with
    Hz = [H, -H_f] (H: H_f at the filter's states ``idx`` of y), so M = M0 + N Hz and N = B K
    (``feedback_maps``'s M0, B)."""
    nz, m = Pz.shape[0], H_f.shape[0]
    n = nz - idx.shape[0]
    N[:, :] = B @ K
    Hz = np.zeros((m, nz))
    for i in range(m):
        for c in range(idx.shape[0]):
            Hz[i, idx[c]] = H_f[i, c]
            Hz[i, n + c] = -H_f[i, c]
    M[:, :] = M0 + N @ Hz
    Pz[:, :] = M @ Pz @ M.T + N @ R @ N.T
    filters.symmetrize(Pz)


@njit(cache=True, nogil=True)
def joint_feedback(Pz, M0):
    """An interval without a measurement: the feedback alone, Pz <- M0 Pz M0^T, symmetrised."""
    Pz[:, :] = M0 @ Pz @ M0.T
    filters.symmetrize(Pz)


class ClosedLoop:
    """The joint covariance ``Pz`` (n + n_f) of y and x_hat, and the filter (an
    ``TruthLinearisedKF`` computing its own P and K) that produces x_hat.

    P0 (n, n): the INS errors' covariance at the start, x_hat = 0; or ``Pz`` to carry on
    from an earlier phase.  layout_f, idx: the filter's layout and its states in y;
    P0_f: the filter's initial covariance (default P0[idx, idx]); fed_back (n_f,) bool.
    """

    def __init__(self, layout_f, idx, fed_back, P0=None, P0_f=None, Pz=None):
        self.idx = np.asarray(idx, dtype=np.int64)
        self.fed_back = np.asarray(fed_back, dtype=bool)
        if Pz is None:
            n = P0.shape[0]
            Pz = np.zeros((n + len(idx), n + len(idx)))
            Pz[:n, :n] = P0
        self.Pz = np.array(Pz, dtype=float)  # its own: the kernels update it in place
        self.n = Pz.shape[0] - len(idx)
        P0_f = Pz[:self.n, :self.n][np.ix_(self.idx, self.idx)] if P0_f is None else P0_f
        self._M0, self._B = feedback_maps(self.n, self.idx, self.fed_back)
        self.kf = filters.TruthLinearisedKF(layout_f, np.array(P0_f, dtype=float), self.fed_back)

    def predict(self, F, Q, F_f, Q_f):
        """One interval: the truth's Phi, Q_d (n, n) and the filter's (n_f, n_f)."""
        self.kf.predict(F_f, Q_f)
        # contiguous copies: the filter's F is often a view across a fancy index's layout
        self._F, self._F_f = np.ascontiguousarray(F), np.ascontiguousarray(self.kf.F)
        joint_predict(self.Pz, self._F, self._F_f, np.ascontiguousarray(Q))

    @property
    def A(self):
        """(n + n_f, n + n_f) the last interval's joint transition diag(F, F_f) (an error
        budget reads it)."""
        n = self.n
        A = np.zeros_like(self.Pz)
        A[:n, :n], A[n:, n:] = self._F, self._F_f
        return A

    def update(self, H_f, R, R_f=None):
        """A measurement (H_f (m, n_f), R (m, m) the covariance of its actual noise), or none
        (m = 0), then the feedback; the filter's gain from its own R_f (default R)."""
        if H_f.shape[0]:
            self.kf.update(np.zeros(H_f.shape[0]), H_f, R if R_f is None else R_f)
            nz = self.Pz.shape[0]
            self.M, self.N = np.empty((nz, nz)), np.empty((nz, H_f.shape[0]))
            joint_update(self.Pz, self._M0, self._B, self.idx, np.ascontiguousarray(self.kf.K),
                         np.ascontiguousarray(H_f), np.ascontiguousarray(R, dtype=float), self.M, self.N)
        else:
            joint_feedback(self.Pz, self._M0)
            self.M, self.N = self._M0, np.zeros((self._M0.shape[0], 0))

    @property
    def P_true(self):
        """(n, n) the covariance of the INS's true errors."""
        return self.Pz[:self.n, :self.n]


def aided_navigation(trajectory, layout, spec, seq, timing, interval, models, vertical,
                     tuning=filters.Tuning(), shares=None, on_step=None):
    """The closed-loop covariance of aided navigation, carried on from the alignment's end.

    Parameters
    ----------
    trajectory, layout, spec, vertical
        As for ``covariance.analyse`` (layout: the full error state).
    seq : alignment.FilterSequence
        The alignment's sequence: its joint covariance and filter covariance at the end.
    timing : insbench.timing.Timing
        The run's timing (the output interval and the navigation duration).
    interval : float
        The filter's predict/update interval [s].
    models : list of estimation.measurements.MeasurementModel
        The aids, in the filter's layout; each is asked at every update time with the INS
        state *on the truth* (its last gyro increment the true omega_ib dt), so H and R are
        taken along the truth, and whether it measures follows its own schedule; the filter's
        gain from its told R (times the tuning's scale), the true errors driven by R_true.
    tuning : filters.Tuning
        The filter's noise scales (its Q_d and R against the truth's).
    shares, on_step : optional
        For an error budget (``estimation.budget``), as ``alignment.filter_sequence``'s:
        ``on_step(A, Qd_shares, M, N, given, recorded)`` after each update, with the joint
        transition A, the shares' Q_d (S, n, n), the update's map z+ = M z- + N v, the
        models that measured (indices into ``models``, in the order of N's columns) and
        whether this update ends an output record.

    Returns
    -------
    covariance.CovarianceResult
        The true errors' covariance at the output epochs (t from t = 0), and ``P_full`` at the end.
    """
    from insbench import attitude, earth
    from insbench.estimation import covariance, errormodel
    from insbench.ins import strapdown
    from insbench.truth import trajectory as truth_cols
    from insbench.timing import whole
    step = whole(interval, timing.dt, "interval", "IMU samples")
    n_up = whole(timing.navigate_s, interval, "navigation duration", "intervals", zero=True)
    per_out = timing.out_every // step
    idx = seq.idx
    loop = ClosedLoop(seq.layout_f, idx, seq.fed_back, P0_f=seq.P_f_end, Pz=np.array(seq.Pz_end))
    t_up = timing.align_s + interval * np.arange(1, n_up + 1)
    truth = trajectory.at(t_up) if n_up else np.empty((0, len(truth_cols.TRUTH_COLUMNS)))
    w_nb = trajectory.body_rates_at(t_up, truth) if n_up else np.empty((0, 3))
    q = attitude.euler_to_quat(truth[:, truth_cols.YAW], truth[:, truth_cols.PITCH], truth[:, truth_cols.ROLL])
    C = attitude.quat_to_dcm(q)
    v = truth[:, truth_cols.VEL]
    w_in = earth.omega_ie_n(truth[:, truth_cols.LAT]) + earth.omega_en_n(truth[:, truth_cols.LAT],
                                                                       truth[:, truth_cols.H], v)
    w_ib = w_nb + np.einsum("kji,kj->ki", C, w_in)
    recs = [loop.P_true.copy()]
    k = 0
    # the truth's steps exactly, the filter's (on the same kinematics) as the run's filter
    # discretises them
    for _, kin, Phi, Qd, index in covariance.steps(trajectory, layout, spec, n_up, interval,
                                                   timing.align_s, vertical, shares=shares):
        Qd_shares, Qd = (None, Qd) if shares is None else (Qd, Qd.sum(axis=0))
        Phi_t, Qd_t, index_f = covariance.discretise(layout, kin, spec, vertical,
                                                     filters.NAVIGATION_DISCRETISATION)
        Phi_f, Qd_f = Phi_t[:, idx][:, :, idx], tuning.Qd(Qd_t[:, idx][:, :, idx])
        for j in range(len(kin)):
            x = strapdown.initial_state(truth[k, truth_cols.LAT], truth[k, truth_cols.LON],
                                        truth[k, truth_cols.H], v[k], q[k])
            x[strapdown.DTH_P0:strapdown.DTH_P0 + 3] = w_ib[k] * timing.dt
            given = [(g, m, i) for g, m, i in ((m.measure(t_up[k], x, None, None), m, i)
                                               for i, m in enumerate(models)) if g is not None]
            loop.predict(Phi[index[j]], Qd[index[j]], Phi_f[index_f[j]], Qd_f[index_f[j]])
            if given:
                loop.update(np.vstack([g[1] for g, _, _ in given]),
                            _block_diag([m.R_true for _, m, _ in given]),
                            tuning.R(_block_diag([g[2] for g, _, _ in given])))
            else:
                loop.update(np.zeros((0, len(idx))), np.zeros((0, 0)))
            k += 1
            if on_step is not None:
                on_step(loop.A, Qd_shares[:, index[j]], loop.M, loop.N, [i for _, _, i in given],
                        k % per_out == 0)
            if k % per_out == 0:
                recs.append(loop.P_true.copy())
    P = np.array(recs)
    t = timing.align_s + timing.output_s * np.arange(len(recs))
    at = np.concatenate([trajectory.at([timing.align_s]), truth[per_out - 1::per_out]])
    T = errormodel.position_to_metres(at[:, truth_cols.LAT], at[:, truth_cols.H])
    P_pos = P[:, errormodel.POS, errormodel.POS]
    return covariance.CovarianceResult(
        t=t, P_ne=T @ P_pos @ np.swapaxes(T, -1, -2),
        var_v=np.einsum("kii->ki", P[:, errormodel.VEL, errormodel.VEL]),
        var_phi=np.einsum("kii->ki", P[:, errormodel.ATT, errormodel.ATT]),
        layout=layout, P_full={float(t[-1]): P[-1]})


def _block_diag(blocks):
    if len(blocks) == 1:
        return blocks[0]
    import scipy.linalg
    return scipy.linalg.block_diag(*blocks)
