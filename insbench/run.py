"""The align-then-navigate run: truth -> IMU errors -> coarse -> fine alignment -> free inertial.

Thin orchestration over ``pipeline`` (truth stream, per-run corruption and
integration on threads), ``alignment`` (coarse methods and the shared filter
sequence) and ``covariance`` (the same phases as a covariance analysis).

Phases on one time axis from t = 0: coarse window [0, coarse], fine alignment
(coarse, align], free inertial navigation (align, align + navigate].  Navigation
errors and TRMS are counted from the end of the alignment.
"""

from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np
from numba import njit

from . import alignment as al, attitude, covariance as cov, errormodel as em, imu_model, pipeline
from . import strapdown as sd, trajectory as tr
from .imu import TruthStream
from .imu_model import ImuErrors, ImuSpec


@dataclass
class AlignmentRecord:
    """Per update j (at seq.t[j]) and run r: phi_true after feedback (runs, J, 3), the state
    estimate before the update (runs, J, n) and the innovation (runs, J, m)."""
    phi: np.ndarray
    x_minus: np.ndarray
    innovation: np.ndarray


@dataclass
class RunResult:
    truth: np.ndarray  # (m, 10) from the end of the alignment (first record at t = align)
    nav: np.ndarray  # (runs, m, 11)
    seq: al.FilterSequence
    align: AlignmentRecord

    def errors(self):
        return pipeline.nav_errors(self.truth, self.nav)


def _coarse(batch, dtheta, dv, truth_c, config, aid_rngs):
    """Coarse attitude (runs, 4) of every run from its measured increments over the window."""
    q = np.empty((batch.runs, 4))
    block = int(round(config.interval / batch.dt))
    for r in range(batch.runs):
        mt, mv = batch.measure(r, dtheta, dv)
        if config.method == "analytic":
            C = al.coarse_analytic(mv.sum(axis=0), mt.sum(axis=0))
        else:
            v_ref = truth_c[:, tr.VEL] + config.velocity_sigma * aid_rngs[r].standard_normal(
                truth_c[:, tr.VEL].shape)
            C = al.coarse_inertial(mt, mv, batch.dt, truth_c[:, tr.LAT], truth_c[:, tr.H], v_ref, block)
        q[r] = attitude.dcm_to_quat(C)
    return q


@njit(cache=True, nogil=True)
def _fine_alignment(x, dtheta, dv, dt, block, K_err, b_err, coef, err_state, rng, comp,
                    Phi, K, H, ref, noise, sig, fb, vert_mode, h_ref, tau_v,
                    q_out, x_minus_out, nu_out):
    """Closed-loop fine alignment of one run: per update j, corrupt and integrate a block of
    true increments, propagate the filter state, update with z = INS - reference (reference =
    truth ref[j] = (v_N, v_E, lat, lon) plus sig * noise[j]), feed the navigation estimate
    back into the strapdown state and reset it (sensor estimates too where fb >= 0)."""
    n_f = Phi.shape[1]
    m = H.shape[0]
    mt = np.empty((block, 3))
    mv = np.empty((block, 3))
    out = np.empty((1, sd.N_OUT))
    x_hat = np.zeros(n_f)
    z = np.empty(m)
    for j in range(Phi.shape[0]):
        k0 = j * block
        imu_model.corrupt_chunk(dtheta[k0:k0 + block], dv[k0:k0 + block], dt, K_err, b_err, coef,
                                err_state, rng, mt, mv)
        for i in range(3):
            for k in range(block):
                mt[k, i] -= comp[0, i] * dt
                mv[k, i] -= comp[1, i] * dt
        sd.integrate(x, mt, mv, dt, block, out, vert_mode, h_ref, tau_v)
        x_hat = Phi[j] @ x_hat
        z[0] = x[sd.VN] - ref[j, 0] - sig[0] * noise[j, 0]
        z[1] = x[sd.VE] - ref[j, 1] - sig[1] * noise[j, 1]
        if m > 2:
            z[2] = (x[sd.LAT] - ref[j, 2]) * H[2, em.DLAT] - sig[2] * noise[j, 2]
            z[3] = (x[sd.LON] - ref[j, 3]) * H[3, em.DLON] - sig[3] * noise[j, 3]
        nu = z - H @ x_hat
        x_minus_out[j] = x_hat
        nu_out[j] = nu
        x_hat = x_hat + K[j] @ nu
        sd.correct_state(x, x_hat[em.PHIN:em.PHIN + 3], x_hat[em.DVN:em.DVN + 3],
                         x_hat[em.DLAT:em.DLAT + 3])
        x_hat[:em.N_NAV] = 0.0
        for s in range(2):
            if fb[s] >= 0:
                for i in range(3):
                    comp[s, i] += x_hat[fb[s] + i]
                    x_hat[fb[s] + i] = 0.0
        q_out[j] = x[sd.Q0:sd.Q0 + 4]


def _check_finite(values, t, labels, phase):
    """values (runs, epochs, k): raise NumericalHealthError at the first non-finite entry."""
    bad = ~np.isfinite(values).all(axis=2)
    if bad.any():
        r, k = np.argwhere(bad)[0]
        raise cov.NumericalHealthError(
            f"run {labels[r]}: non-finite {phase} state at t = {t[min(k, len(t) - 1)]:.1f} s")


def _record(x, t):
    """A navigation record (runs, N_OUT) of the current states, in ``OUT_COLUMNS`` order."""
    return np.column_stack([np.full(x.shape[0], t), x[:, sd.LAT], x[:, sd.LON],
                            x[:, sd.HGT], x[:, sd.V], x[:, sd.Q]])


def align_and_navigate(trajectory, spec: ImuSpec, errors: ImuErrors, imu_rngs, aid_rngs,
                       config: al.AlignmentConfig, navigate, dt=0.01, out_every=100,
                       workers=None, layout=None, chunk_s=600.0, run_ids=None):
    """Run the whole align-then-navigate sequence for a batch of runs (one filter state per run).

    imu_rngs, aid_rngs: one Generator per run for the IMU errors and for the aiding
    (reference) noise.  The fine alignment's covariance and gains are shared
    (``alignment.filter_sequence``); each run has its own state estimate.
    A non-finite state stops everything with :class:`covariance.NumericalHealthError`
    naming the run (``run_ids`` label the runs) and the time.  Returns a :class:`RunResult`.
    """
    workers = workers or pipeline.default_workers()
    layout = layout or em.StateLayout.from_spec(spec)
    block = int(round(config.interval / dt))
    n_c = int(round(config.coarse / dt))
    n_align = n_c + config.n_updates * block
    if (abs(block * dt - config.interval) > 1e-9 or abs(n_c * dt - config.coarse) > 1e-9
            or n_c % block or n_align % out_every):
        raise ValueError("alignment: the interval and the coarse window must be whole numbers of "
                         "IMU samples, the window a multiple of the interval, and the alignment a "
                         "multiple of the output interval")
    P0 = al.initial_covariance(layout, spec, trajectory, config)
    seq = al.filter_sequence(trajectory, layout, spec, P0, config)
    batch = pipeline.Batch(trajectory, errors, imu_rngs, dt, out_every)
    runs = batch.runs
    # coarse window: the truth at every interval is the reference of the inertial method
    ts = TruthStream(trajectory, dt, out_every=block)
    dtheta, dv, truth = ts.next(n_c)
    truth_c = np.vstack([trajectory.at([0.0]), truth])
    q = _coarse(batch, dtheta, dv, truth_c, config, aid_rngs)
    for r in range(runs):
        batch.x[r] = sd.initial_state(truth[-1, tr.LAT], truth[-1, tr.LON], truth[-1, tr.H],
                                      truth[-1, tr.VEL], q[r])
        batch.x[r, sd.K_SAMPLE] = n_c
    # fine alignment: truth of the whole phase, then one compiled loop per run
    lay_f = seq.layout_f
    J, m = len(seq.t), seq.H.shape[0]
    dtheta, dv, truth = ts.next(J * block)  # one truth record per update
    ref = np.ascontiguousarray(truth[:, [tr.VN, tr.VE, tr.LAT, tr.LON]])  # what z compares
    sig = np.array([config.velocity_sigma] * 2 + [config.position_sigma] * 2)[:m]
    fb = np.array([lay_f[b].start if config.feedback_biases and b in lay_f else -1
                   for b in ("b_g", "b_a")])
    rec = AlignmentRecord(phi=np.empty((runs, J, 3)), x_minus=np.empty((runs, J, lay_f.n)),
                          innovation=np.empty((runs, J, m)))
    q_ins = np.empty((runs, J, 4))
    Phi, K, H = (np.ascontiguousarray(a) for a in (seq.Phi, seq.K, seq.H))

    def align_run(r):
        noise = aid_rngs[r].standard_normal((J, m))
        _fine_alignment(batch.x[r], dtheta, dv, dt, block, *batch._kargs[r], batch.err_state[r],
                        batch.rngs[r], batch.compensation[r], Phi, K, H, ref, noise, sig, fb,
                        *batch.vert, q_ins[r], rec.x_minus[r], rec.innovation[r])
    with ThreadPoolExecutor(max_workers=workers) as pool:
        list(pool.map(align_run, range(runs)))
    q_true = attitude.euler_to_quat(truth[:, tr.YAW], truth[:, tr.PITCH], truth[:, tr.ROLL])
    rec.phi[:] = attitude.attitude_error(q_ins, q_true[None])
    truth_end = truth[-1:]
    labels = list(range(runs)) if run_ids is None else list(run_ids)
    _check_finite(np.concatenate([rec.x_minus.reshape(runs, -1), batch.x], axis=1)[:, None],
                  truth_end[:, tr.T], labels, "alignment")
    nav_end = _record(batch.x, truth_end[0, tr.T])[:, None]
    # free inertial navigation
    ts.out_every = out_every
    chunks = []
    for c in pipeline.stream(batch, navigate, chunk_s, workers, truth_stream=ts):
        _check_finite(c.nav, c.truth[:, tr.T], labels, "navigation")
        chunks.append(c)
    return RunResult(truth=np.concatenate([truth_end] + [c.truth for c in chunks]),
                     nav=np.concatenate([nav_end] + [c.nav for c in chunks], axis=1),
                     seq=seq, align=rec)


def covariance_run(trajectory, spec: ImuSpec, config: al.AlignmentConfig, navigate, step=10.0,
                   alignment="filter", layout=None, full_at=()):
    """Covariance analysis of the same phases; TRMS counted from the end of the alignment.

    ``alignment``: "filter" (the fine-alignment filter's covariance, cross-covariances
    with the sensor states kept), "independent" (the self-alignment attitude errors
    taken independent of the biases, as the paper's eq 48 does) or "none".
    ``full_at``: times [s, from t = 0] at which the full covariance is kept.
    Returns (CovarianceResult of the navigation phase, FilterSequence or None).
    """
    layout = layout or em.StateLayout.from_spec(spec)
    seq = None
    if alignment == "filter":
        seq = al.filter_sequence(trajectory, layout, spec,
                                 al.initial_covariance(layout, spec, trajectory, config), config)
        P0 = seq.P_end
    elif alignment == "independent":
        P0 = cov.initial_covariance(layout, spec,
                                    cov.independent_alignment_sigma(spec, trajectory.lat0,
                                                                    trajectory.C_bn0))
    elif alignment == "none":
        P0 = cov.initial_covariance(layout, spec)
    else:
        raise ValueError(f"unknown alignment option {alignment!r}")
    res = cov.analyse(trajectory, spec, navigate, step, P0=P0, layout=layout,
                      t_start=config.duration, full_at=full_at)
    return res, seq
