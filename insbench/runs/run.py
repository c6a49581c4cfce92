"""The align-then-navigate run: truth -> IMU errors -> coarse -> fine alignment -> free inertial.

Thin orchestration over ``ins.pipeline`` (truth stream, per-run corruption and
integration on threads), ``ins.coarse`` (the coarse methods), ``estimation.alignment``
(the fine-alignment filter and its aids) and ``estimation.covariance`` (the same phases as
a covariance analysis).

Phases on one time axis from t = 0 (``insbench.timing``): coarse window [0, coarse],
fine alignment (coarse, align], free inertial navigation (align, align + navigate].
Navigation errors and TRMS are counted from the end of the alignment.

The fine alignment drives a filter behind ``estimation.filters.NavigationFilter`` with
the measurement models of ``estimation.measurements``, one update per interval.  A
compiled filter (``filters.runs_compiled``: the default ``ErrorStateKF``) shares its gains
over the batch, so its P and K are computed once (``alignment.filter_sequence``) and each
run's state update runs in the compiled loop ``_fine_alignment``; any other filter is
driven through the interface, epoch by epoch (``_fine_alignment_driven``).  Both do the same
arithmetic for the same filter (``tests/estimation/test_filters.py``).
"""

from concurrent.futures import ThreadPoolExecutor
from collections import namedtuple
from dataclasses import dataclass

import numpy as np
from numba import njit
import scipy.linalg

from insbench import attitude
from insbench.estimation import alignment, covariance, errormodel, filters, measurements
from insbench.ins import coarse as coarse_alignment, pipeline, strapdown
from insbench.sensors import imu_errors
from insbench.sensors.imu_errors import ImuErrors, ImuSpec
from insbench.timing import Timing, whole
from insbench.truth import trajectory as truth_cols
from insbench.truth.ideal_imu import TruthStream


#: the compiled loops' arguments in named groups (numba takes named tuples of arrays):
#: one run's IMU error kernel (``imu_errors.kernel_args``: K (2, 3, 3), b dt (2, 3), coef
#: (2, 5, 3)), its error state and its bias compensation (2, 3) (``pipeline.Batch``)
ImuRun = namedtuple("ImuRun", "K_err b_err coef err_state comp")
#: the filter's model of a chunk of intervals: Phi, Qd (k, n, n) and each interval's index
Model = namedtuple("Model", "Phi Qd index")
#: the compiled ES-KF of one run: x (n,), P (n, n), fed_back (n,) bool, fb (2,) the first
#: slot of the compensated bias blocks (-1: not fed back)
FilterRun = namedtuple("FilterRun", "x P fed_back fb")
#: a run's recorded aids at the update times (``_compiled_aids``)
AidSchedule = namedtuple("AidSchedule", "kinds rows values offsets levers rdiag cols")
#: the shared-gain fine alignment: the sequence's Phi, K and H, and the references
#: (ref (J, 4) the truth z compares with, noise (J, m) the run's draws, sig (m,) their sigma)
Gains = namedtuple("Gains", "Phi K H")
References = namedtuple("References", "ref noise sig")
#: the fine alignment's records of one run: q (J, 4), x_minus (J, n), innovation (J, m) and
#: the filter state at the end (n,)
AlignOut = namedtuple("AlignOut", "q x_minus innovation x_end")


@dataclass
class AlignmentRecord:
    """Per update j (at seq.t[j]) and run r: phi_true after feedback (runs, J, 3), the state
    estimate before the update (runs, J, n) and the innovation (runs, J, m; NaN where an
    aid had no measurement)."""
    phi: np.ndarray
    x_minus: np.ndarray
    innovation: np.ndarray


@dataclass
class RunResult:
    truth: np.ndarray  # (m, 10) from the end of the alignment (first record at t = align)
    nav: np.ndarray  # (runs, m, 11)
    seq: alignment.FilterSequence
    align: AlignmentRecord
    #: aided navigation: the filter's variances of the nine navigation error states (runs, m, 9)
    #: at the records (errormodel's order and units), else None
    nav_var: np.ndarray = None
    #: aided navigation: each aid's innovation (runs, m, k) at the records (the update of that
    #: epoch; NaN where the aid gave nothing), named by ``innovation_names`` (k,)
    nav_innovation: np.ndarray = None
    innovation_names: tuple = ()
    #: aided navigation, for the consistency checks: the filter's covariance of the judged
    #: states (``judged``; runs, m, k * k) at the records, and per aid (in the
    #: order of the models) its NIS and its first innovation row over sqrt(S) (runs, m, n_aids)
    nav_P: np.ndarray = None
    nav_nis: np.ndarray = None
    nav_nun: np.ndarray = None
    #: the judged states (``errormodel.judged_states`` of the filter's layout), the filter's
    #: estimate of them (runs, m, k) and the IMU compensation [gyro, accel] (runs, m, 6) at
    #: the records: with the drawn sensor errors, the estimation error of the bias states
    judged: np.ndarray = None
    judged_blocks: tuple = ()  #: the ``errormodel.JUDGED_BLOCKS`` among them, in order
    imu_errors: ImuErrors = None  #: the batch's drawn IMU errors
    #: the filter at the end of the fine alignment: its estimate (runs, k) and covariance
    #: (runs, k, k) of the judged states, and the IMU compensation (runs, 6)
    align_x: np.ndarray = None
    align_P: np.ndarray = None
    align_comp: np.ndarray = None
    nav_x: np.ndarray = None
    nav_comp: np.ndarray = None
    #: the IMU's turntable (``truth.turntable.Schedule``) or None: the attitude errors are
    #: then the IMU's
    table: object = None

    def errors(self, read=None):
        """``pipeline.nav_errors`` of the records; ``read``: the table angles the INS read
        (runs, m, 2), for the ship's attitude it reports."""
        return pipeline.nav_errors(self.truth, self.nav, self.table, read)


def _coarse(batch, dtheta, dv, truth_c, config, aid_rngs, block):
    """Coarse attitude (runs, 4) of every run from its measured increments over the window."""
    q = np.empty((batch.runs, 4))
    for r in range(batch.runs):
        mt, mv = batch.measure(r, dtheta, dv)
        if config.method == "analytic":
            C = coarse_alignment.coarse_analytic(mv.sum(axis=0), mt.sum(axis=0))
        else:
            v_ref = truth_c[:, truth_cols.VEL] + config.velocity_sigma * aid_rngs[r].standard_normal(
                truth_c[:, truth_cols.VEL].shape)
            C = coarse_alignment.coarse_inertial(mt, mv, batch.dt, truth_c[:, truth_cols.LAT],
                                                 truth_c[:, truth_cols.H], v_ref, block)
        q[r] = attitude.dcm_to_quat(C)
    return q


@njit(cache=True, nogil=True, inline="always")
def _measure_block(dtheta, dv, dt, imu, rng, mt, mv):
    """mt, mv (n, 3) <- one run's measured increments of a block of true ones: corrupted
    (``imu_errors.corrupt_chunk``; imu an ``ImuRun``), less the bias compensation
    imu.comp (2, 3) times dt (the compiled twin of ``pipeline.Batch.measure``)."""
    imu_errors.corrupt_chunk(dtheta, dv, dt, imu.K_err, imu.b_err, imu.coef, imu.err_state, rng, mt, mv)
    comp = imu.comp
    for i in range(3):
        for k in range(dtheta.shape[0]):
            mt[k, i] -= comp[0, i] * dt
            mv[k, i] -= comp[1, i] * dt


@njit(cache=True, nogil=True)
def _fine_alignment(x, dtheta, dv, dt, block, imu, rng, gains, refs, fb, vert, out_):
    """Closed-loop fine alignment of one run with shared gains (``filters.ErrorStateKF``'s
    predict, update and feedback on x alone): per update j, corrupt and integrate a block of
    true increments, propagate the filter state, update with z = INS - reference (the
    ``ReferenceVelocity`` and ``ReferencePosition`` models: reference = truth ref[j] =
    (v_N, v_E, lat, lon) plus sig * noise[j]), feed the navigation estimate back into the
    strapdown state and reset it (sensor estimates too where fb >= 0); x_end (n_f,) <- the
    filter state at the end (what aided navigation carries on from).  imu an ``ImuRun``,
    gains ``Gains``, refs ``References``, vert (mode, h_ref, tau), out_ an ``AlignOut``."""
    Phi, K, H = gains.Phi, gains.K, gains.H
    ref, noise, sig = refs.ref, refs.noise, refs.sig
    vert_mode, h_ref, tau_v = vert
    q_out, x_minus_out, nu_out, x_end = out_.q, out_.x_minus, out_.innovation, out_.x_end
    comp = imu.comp
    n_f = Phi.shape[1]
    m = H.shape[0]
    mt = np.empty((block, 3))
    mv = np.empty((block, 3))
    out = np.empty((1, strapdown.N_OUT))
    x_hat = np.zeros(n_f)
    z = np.empty(m)
    for j in range(Phi.shape[0]):
        k0 = j * block
        _measure_block(dtheta[k0:k0 + block], dv[k0:k0 + block], dt, imu, rng, mt, mv)
        strapdown.integrate(x, mt, mv, dt, block, out, vert_mode, h_ref, tau_v)
        x_hat = Phi[j] @ x_hat
        z[0] = x[strapdown.VN] - ref[j, 0] - sig[0] * noise[j, 0]
        z[1] = x[strapdown.VE] - ref[j, 1] - sig[1] * noise[j, 1]
        if m > 2:
            z[2] = (x[strapdown.LAT] - ref[j, 2]) * H[2, errormodel.DLAT] - sig[2] * noise[j, 2]
            z[3] = (x[strapdown.LON] - ref[j, 3]) * H[3, errormodel.DLON] - sig[3] * noise[j, 3]
        nu = z - H @ x_hat
        x_minus_out[j] = x_hat
        nu_out[j] = nu
        x_hat = x_hat + K[j] @ nu
        strapdown.correct_state(x, x_hat[errormodel.PHIN:errormodel.PHIN + 3],
                                x_hat[errormodel.DVN:errormodel.DVN + 3],
                                x_hat[errormodel.DLAT:errormodel.DLAT + 3])
        x_hat[:errormodel.N_NAV] = 0.0
        for s in range(2):
            if fb[s] >= 0:
                for i in range(3):
                    comp[s, i] += x_hat[fb[s] + i]
                    x_hat[fb[s] + i] = 0.0
        q_out[j] = x[strapdown.Q0:strapdown.Q0 + 4]
    x_end[:] = x_hat


#: the sensor blocks whose fed-back estimate compensates the IMU: Batch.compensation rows
COMPENSATED = ("b_g", "b_a")


class _Driver:
    """Drives run r's filter through the interface (``filters.NavigationFilter``): one home
    for the verbs the runner calls, in both phases.  ``propagate`` hands the filter an
    ``Interval`` only if it overrides ``propagate`` (else ``predict(Phi, Qd)``: nothing else
    to build); ``update`` stacks what the models gave (R block-diagonal, the tuning's:
    ``Tuning.R``); ``feed_back`` applies ``feedback()`` (``_feed_back``)."""

    def __init__(self, batch, r, filt, spec_f, tuning):
        self.batch, self.r, self.filt = batch, r, filt
        self.spec_f, self.tuning = spec_f, tuning
        self.total = type(filt).propagate is not filters.NavigationFilter.propagate
        mode, h_ref, tau = batch.vert
        self.vertical, self.h_ref = strapdown.VerticalChannel(mode, tau), h_ref
        self.x_start = batch.x[r].copy()
        self.slots = _compensated_slots(filt.layout)
        self.gives_S = filters.gives_S(filt)

    def propagate(self, t, Phi, Qd, mt, mv):
        x = self.batch.x[self.r]
        if self.total:
            self.filt.propagate(filters.Interval(t, self.batch.dt, Phi, Qd, self.x_start, x.copy(),
                                                 mt, mv, self.filt.layout, self.spec_f,
                                                 self.vertical, self.h_ref,
                                                 self.tuning.process_noise_scale))
        else:
            self.filt.predict(Phi, Qd)

    def update(self, given):
        """given: the models' (z, H, R) at this epoch (None left out); returns the innovation."""
        if len(given) == 1:
            z, H, R = given[0]
        else:
            z, H, R = (np.concatenate([g[0] for g in given]), np.vstack([g[1] for g in given]),
                       scipy.linalg.block_diag(*[g[2] for g in given]))
        return self.filt.update(z, H, self.tuning.R(R))

    def feed_back(self):
        _feed_back(self.batch, self.r, self.filt, self.slots)
        if self.total:
            self.x_start[:] = self.batch.x[self.r]


def _fine_alignment_driven(drv, models, seq, block, dtheta, dv, truth, rng, q_out, x_minus_out,
                           nu_out):
    """The fine alignment of run r driven through the filter interface: per update j,
    integrate a block, propagate, ask every model, update with what they gave (nothing
    inside their outages), feed back into the strapdown state and, for the bias blocks,
    into the IMU compensation."""
    batch, r = drv.batch, drv.r
    out = np.empty((1, strapdown.N_OUT))
    x = batch.x[r]
    raw_t, raw_v = batch.corrupt(r, dtheta, dv)  # the phase at once (one compiled call)
    for j in range(len(seq.t)):
        k0 = j * block
        mt, mv = batch.compensate(r, raw_t[k0:k0 + block], raw_v[k0:k0 + block])
        strapdown.integrate(x, mt, mv, batch.dt, block, out, *batch.vert)
        drv.propagate(seq.t[j], seq.Phi[j], seq.Qd[j], mt, mv)
        x_minus_out[j] = drv.filt.x
        got = [m.measure(seq.t[j], x, truth[j], rng) for m in models]
        nu_out[j] = np.nan
        given = [g for g in got if g is not None]
        if given:
            cols = np.concatenate([np.full(m.size, g is not None) for m, g in zip(models, got)])
            nu_out[j, cols] = drv.update(given)
        drv.feed_back()
        q_out[j] = x[strapdown.Q]


def _compensated_slots(layout):
    """[(row of Batch.compensation, the block's slice in ``layout``)] of the bias blocks the
    layout has (``COMPENSATED``)."""
    return [(s, layout[name]) for s, name in enumerate(COMPENSATED) if name in layout]


def _feed_back(batch, r, filt, slots=None):
    """The filter's ``feedback()`` into run r: navigation errors out of the strapdown state,
    the bias blocks into the IMU compensation (slots: ``_compensated_slots`` of its layout)."""
    fb = filt.feedback()
    strapdown.correct_state(batch.x[r], fb[errormodel.ATT], fb[errormodel.VEL], fb[errormodel.POS])
    for s, block in (_compensated_slots(filt.layout) if slots is None else slots):
        batch.compensation[r, s] += fb[block]


def _check_finite(values, t, labels, phase):
    """values (runs, epochs, k): raise NumericalHealthError at the first non-finite entry."""
    bad = ~np.isfinite(values).all(axis=2)
    if bad.any():
        r, k = np.argwhere(bad)[0]
        raise covariance.NumericalHealthError(
            f"run {labels[r]}: non-finite {phase} state at t = {t[min(k, len(t) - 1)]:.1f} s")


def _record(x, t):
    """A navigation record (runs, N_OUT) of the current states, in ``OUT_COLUMNS`` order."""
    return np.column_stack([np.full(x.shape[0], t), x[:, strapdown.LAT], x[:, strapdown.LON],
                            x[:, strapdown.HGT], x[:, strapdown.V], x[:, strapdown.Q]])


def align_and_navigate(trajectory, spec: ImuSpec, errors: ImuErrors, imu_rngs, aid_rngs,
                       config: alignment.AlignmentConfig, timing: Timing, vertical=strapdown.HOLD,
                       workers=None, layout=None, chunk_s=600.0, run_ids=None,
                       filter_factory=filters.ErrorStateKF,
                       aids=None, navigation_aids=None, navigation_interval=1.0,
                       tuning=filters.Tuning(), table=None):
    """Run the whole align-then-navigate sequence for a batch of runs (one filter per run).

    Parameters
    ----------
    trajectory : truth.trajectory.Trajectory
        The true motion, alignment phase included (t = 0 starts the coarse window).
    spec : sensors.imu_errors.ImuSpec
        The IMU error specification (the covariance and the filter's models).
    errors : sensors.imu_errors.ImuErrors
        This batch's drawn IMU errors, ``runs`` of them.
    imu_rngs, aid_rngs : list of numpy.random.Generator, one per run
        The IMU errors' and the aiding (reference) noise's streams.
    config : estimation.alignment.AlignmentConfig
    timing : insbench.timing.Timing
        IMU interval, output decimation, alignment blocks and the navigation duration;
        its alignment must agree with ``config``.
    vertical : ins.strapdown.VerticalChannel
    workers : int, optional
        Threads (the kernels release the GIL); default: the cores.
    layout : errormodel.StateLayout, optional
        The full error state; default: every error of ``spec``.
    chunk_s : float
        Integration chunk [s] of the navigation phase (the results do not depend on it).
    run_ids : list of int, optional
        Labels of the runs in error messages.
    filter_factory : callable, optional
        ``filter_factory(layout_f, P0_f, fed_back) -> NavigationFilter`` for each run.  A
        compiled class (``filters.runs_compiled``: the default ``ErrorStateKF``) runs on the
        compiled path, its gains shared over the batch in the alignment, where every aid's
        model is compiled too; any other factory (or ``filters.driven(cls)``) is driven
        through the interface.
    aids : list of estimation.measurements.MeasurementModel, optional
        The fine alignment's measurement models in the filter's layout (``seq.layout_f``),
        instead of the reference velocity (and position) of ``config``; needs a driven
        ``filter_factory`` (the shared sequence assumes the references at every update).
    navigation_aids : callable, optional
        ``navigation_aids(r, layout_f) -> [MeasurementModel]``: run r's aids after the
        alignment (e.g. ``measurements.GnssPosition`` on its simulated record).  The
        navigation is then aided: the alignment's filter carries on, predicting every
        ``navigation_interval`` [s] and
        updating with what the models give; ``RunResult.nav_var`` holds its variances.
    tuning : estimation.filters.Tuning
        The filter's process- and measurement-noise scales against the truth's (the truth,
        the simulated sensors, is not changed), in both phases.
    table : truth.turntable.Schedule, optional
        The IMU's turntable on the trajectory's time: the truth's increments are the IMU's,
        the fine alignment's filter sees the sensor errors through it (``filter_sequence``),
        and the attitude errors are the IMU's.  It must be stopped through the coarse
        window (the coarse methods take the IMU for the ship); unaided only.

    Returns
    -------
    RunResult
        truth (m, 10) and nav (runs, m, 11) from the end of the alignment at the output
        interval; the alignment's FilterSequence and AlignmentRecord.

    A non-finite state stops everything with :class:`covariance.NumericalHealthError`
    naming the run and the time.
    """
    if (timing.coarse_s, timing.update_s, timing.align_s) != (config.coarse, config.interval,
                                                             config.duration):
        raise ValueError("align_and_navigate: the timing's alignment differs from the config's")
    if aids is not None and filters.runs_compiled(filter_factory):
        raise ValueError("align_and_navigate: aids other than the alignment's references need a "
                         "filter driven through the interface (filter_factory, e.g. "
                         "filters.driven(ErrorStateKF))")
    if table is not None and (navigation_aids is not None or table.start < timing.coarse_s):
        raise ValueError("align_and_navigate: a turntable needs an unaided navigation and the "
                         "table stopped through the coarse window")
    workers = workers or pipeline.default_workers()
    layout = layout or errormodel.StateLayout.from_spec(spec)
    dt, block = timing.dt, timing.block
    P0 = alignment.initial_covariance(layout, spec, trajectory, config)
    seq = alignment.filter_sequence(trajectory, layout, spec, P0, config, vertical, tuning,
                                    table=table)
    batch = pipeline.Batch(trajectory, errors, imu_rngs, dt, timing.out_every, vertical, table=table)
    runs = batch.runs
    # coarse window: the truth at every interval is the reference of the inertial method
    ts = TruthStream(trajectory, dt, out_every=block, table=table)
    dtheta, dv, truth = ts.next(timing.coarse)
    truth_c = np.vstack([trajectory.at([0.0]), truth])
    q = _coarse(batch, dtheta, dv, truth_c, config, aid_rngs, block)
    if config.heading_offset:  # C_bn <- Rz(offset) C_bn: the heading grows by the offset
        q = attitude.quat_mult(attitude.rotvec_to_quat(np.array([0.0, 0.0, config.heading_offset])), q)
    for r in range(runs):
        batch.x[r] = strapdown.initial_state(truth[-1, truth_cols.LAT], truth[-1, truth_cols.LON],
                                             truth[-1, truth_cols.H], truth[-1, truth_cols.VEL], q[r])
        batch.x[r, strapdown.K_SAMPLE] = timing.coarse
    # fine alignment: truth of the whole phase (one record per update), then one filter per run
    lay_f = seq.layout_f
    run_models = None if navigation_aids is None else [navigation_aids(r, lay_f) for r in range(runs)]
    # the compiled path: a compiled filter, and every navigation aid's model compiled too (a
    # model of the user's is asked through ``measure``: the filter object is then driven)
    compiled = filters.runs_compiled(filter_factory) and (run_models is None or all(
        mod.compiled for models_r in run_models for mod in models_r))
    models = aids if aids is not None else alignment.measurement_models(
        lay_f, config, trajectory.lat0, trajectory.h0)
    J, m = timing.n_updates, sum(model.size for model in models)
    dtheta, dv, truth = ts.next(J * block)
    rec = AlignmentRecord(phi=np.empty((runs, J, 3)), x_minus=np.empty((runs, J, lay_f.n)),
                          innovation=np.empty((runs, J, m)))
    q_ins = np.empty((runs, J, 4))
    run_filters = None
    if compiled:
        x_end = np.zeros((runs, lay_f.n))
        align_run = _compiled_alignment(batch, seq, config, block, dtheta, dv, truth, aid_rngs,
                                        q_ins, rec, x_end)
        if run_models is not None:  # the compiled ES-KF carries on: its state and covariance
            run_filters = [(x_end[r], np.array(seq.P_f_end)) for r in range(runs)]
    else:
        P0_f = P0[np.ix_(seq.idx, seq.idx)]
        run_filters = [_Driver(batch, r, filter_factory(lay_f, P0_f, seq.fed_back), spec, tuning)
                       for r in range(runs)]

        def align_run(r):
            _fine_alignment_driven(run_filters[r], models, seq, block, dtheta, dv, truth,
                                   aid_rngs[r], q_ins[r], rec.x_minus[r], rec.innovation[r])
    with ThreadPoolExecutor(max_workers=workers) as pool:
        list(pool.map(align_run, range(runs)))
    rec.phi[:] = attitude.attitude_error(q_ins, pipeline.true_attitude(truth, table)[None])
    truth_end = truth[-1:]
    labels = list(range(runs)) if run_ids is None else list(run_ids)
    _check_finite(np.concatenate([rec.x_minus.reshape(runs, -1), batch.x], axis=1)[:, None], truth_end[:, truth_cols.T], labels, "alignment")
    nav_end = _record(batch.x, truth_end[0, truth_cols.T])[:, None]
    # the filter at the end of the alignment, for the consistency checks
    judged = errormodel.judged_states(lay_f)
    if compiled:
        align_x = x_end[:, judged]
        align_P = np.repeat(seq.P_f_end[np.ix_(judged, judged)][None], runs, axis=0)
    else:
        align_x = np.array([d.filt.x[judged] for d in run_filters])
        align_P = np.array([d.filt.P[np.ix_(judged, judged)] for d in run_filters])
    align_end = dict(align_x=align_x, align_P=align_P, align_comp=batch.compensation.reshape(runs, 6).copy(),
                     judged=judged, judged_blocks=tuple(b for b in errormodel.JUDGED_BLOCKS if b in lay_f),
                     imu_errors=batch.errors)
    ts.out_every = timing.out_every
    if run_models is not None:
        res = _aided(trajectory, layout, spec, timing, vertical, batch, ts, compiled, run_filters,
                     run_models, seq, rec, truth_end, nav_end, navigation_interval, chunk_s,
                     workers, labels, tuning)
        for key in ("align_x", "align_P", "align_comp"):
            setattr(res, key, align_end[key])
        return res
    # free inertial navigation
    chunks = []
    for c in pipeline.stream(batch, timing.navigate_s, chunk_s, workers, truth_stream=ts):
        _check_finite(c.nav, c.truth[:, truth_cols.T], labels, "navigation")
        chunks.append(c)
    return RunResult(truth=np.concatenate([truth_end] + [c.truth for c in chunks]),
                     nav=np.concatenate([nav_end] + [c.nav for c in chunks], axis=1),
                     seq=seq, align=rec, table=table, **align_end)


def _aided(trajectory, layout, spec, timing, vertical, batch, ts, compiled, run_filters, run_models,
           seq, rec, truth_end, nav_end, interval, chunk_s, workers, labels, tuning):
    """The aided navigation phase: per update interval, every run integrates its block, its
    filter predicts (Phi, Qd of the interval, shared: along the truth), asks its models and
    updates, and feeds back; records at the output interval after the feedback.

    run_filters: per run the compiled ES-KF's (x, P) where ``compiled`` (``_aided_kernel``,
    the same arithmetic), else a ``_Driver`` of its filter (``_navigate_driven``)."""
    step = whole(interval, timing.dt, "navigation_interval", "IMU samples")
    if timing.out_every % step:
        raise ValueError("aided navigation: the output interval must be a whole number of "
                         "navigation intervals")
    n_up = whole(timing.navigate_s, interval, "navigation duration", "navigation intervals", zero=True)
    runs, idx = batch.runs, seq.idx
    var0 = np.array([np.diag(f[1] if compiled else f.filt.P)[:errormodel.N_NAV]
                     for f in run_filters])[:, None]
    fb_mask = np.asarray(seq.fed_back, dtype=bool)
    fb = np.array([seq.layout_f[b].start if b in seq.layout_f and fb_mask[seq.layout_f[b].start]
                   else -1 for b in COMPENSATED])
    n_nu, n_aids = sum(m.size for m in run_models[0]), len(run_models[0])
    judged = errormodel.judged_states(seq.layout_f)
    kj = len(judged)
    P0s = np.array([(f[1] if compiled else f.filt.P)[np.ix_(judged, judged)].ravel() for f in run_filters])
    x0s = np.array([(f[0] if compiled else f.filt.x)[judged] for f in run_filters])
    truths = [truth_end]
    store = _Records(runs, dict(nav=strapdown.N_OUT, var=errormodel.N_NAV, nu=n_nu, P=kj * kj, x=kj,
                                comp=6, nis=n_aids, nun=n_aids),
                     first=dict(nav=nav_end, var=var0, nu=np.full((runs, 1, n_nu), np.nan),
                                P=P0s[:, None], x=x0s[:, None],
                                comp=batch.compensation.reshape(runs, 1, 6).copy(),
                                nis=np.full((runs, 1, n_aids), np.nan),
                                nun=np.full((runs, 1, n_aids), np.nan)))
    for k, kin, Phi, Qd, index in covariance.steps(
            trajectory, layout, spec, n_up, interval, timing.align_s, vertical,
            chunk_samples=max(1, int(chunk_s / interval)) * max(1, int(round(interval / 0.1))),
            method=filters.NAVIGATION_DISCRETISATION):
        n = len(kin)
        Phi_f, Qd_f = Phi[:, idx][:, :, idx], tuning.Qd(Qd[:, idx][:, :, idx])
        dtheta, dv, truth = ts.next(n * step)
        t_up = timing.align_s + interval * (k + 1 + np.arange(n))
        c = store.chunk(len(truth))

        if compiled:
            Phi_c, Qd_c = np.ascontiguousarray(Phi_f), np.ascontiguousarray(Qd_f)

            def one(r):
                xf, Pf = run_filters[r]
                try:
                    _aided_kernel(batch.x[r], dtheta, dv, batch.dt, step, timing.out_every,
                                  _imu_run(batch, r), batch.rngs[r], Model(Phi_c, Qd_c, index),
                                  FilterRun(xf, Pf, fb_mask, fb),
                                  AidSchedule(*_compiled_aids(run_models[r], t_up, tuning)), judged,
                                  batch.vert, tuple(c[f][r] for f in _Records.KERNEL_ORDER))
                except np.linalg.LinAlgError as e:  # S = H P H^T + R not finite
                    raise covariance.NumericalHealthError(
                        f"run {labels[r]}: the filter's covariance is no longer finite in "
                        f"navigation between t = {t_up[0]:.1f} and {t_up[-1]:.1f} s ({e})") from None
        else:
            def one(r):
                _navigate_driven(run_filters[r], run_models[r], Phi_f, Qd_f, index, t_up, step,
                                 dtheta, dv, {f: a[r] for f, a in c.items()}, judged)
        with ThreadPoolExecutor(max_workers=workers) as pool:
            list(pool.map(one, range(runs)))
        _check_finite(c["nav"], truth[:, truth_cols.T], labels, "navigation")
        truths.append(truth)
    r = store.joined()
    return RunResult(truth=np.concatenate(truths), nav=r["nav"], seq=seq, imu_errors=batch.errors,
                     align=rec, nav_var=r["var"], nav_innovation=r["nu"],
                     innovation_names=measurements.innovation_names(run_models[0]),
                     nav_P=r["P"], nav_nis=r["nis"], nav_nun=r["nun"], judged=judged,
                     judged_blocks=tuple(b for b in errormodel.JUDGED_BLOCKS if b in seq.layout_f),
                     nav_x=r["x"], nav_comp=r["comp"])


class _Records:
    """The aided navigation's per-run record store: for each field (``fields``: name ->
    width) one array (runs, epochs, width), the record at the end of the alignment
    (``first``) then a chunk of epochs at a time (``chunk``: the new arrays, filled in
    place by the loops), joined in time at the end (``joined``).  The fields: ``nav`` the
    INS record (``strapdown.OUT_COLUMNS``), ``var`` the filter's variances of the nine
    navigation errors, ``nu`` the innovations (NaN where no aid measured), ``P`` and ``x``
    the filter's covariance and estimate of the judged states, ``comp`` the IMU
    compensation, ``nis`` and ``nun`` per aid its NIS and first normalised innovation."""

    #: the fields in the order of ``_aided_kernel``'s output arguments
    KERNEL_ORDER = ("nav", "var", "nu", "P", "nis", "nun", "x", "comp")

    def __init__(self, runs, fields, first):
        self.runs, self.fields = runs, fields
        self.parts = {k: [first[k]] for k in fields}

    def chunk(self, epochs):
        c = {k: np.empty((self.runs, epochs, w)) for k, w in self.fields.items()}
        for k, a in c.items():
            self.parts[k].append(a)
        return c

    def joined(self):
        return {k: np.concatenate(v, axis=1) for k, v in self.parts.items()}


def _navigate_driven(drv, models, Phi_f, Qd_f, index, t_up, step, dtheta, dv, out, judged):
    """Run r's aided navigation over one chunk of updates (see ``_aided``); out: its
    arrays of the chunk, by field of ``_Records``."""
    nav_out, var_out, nu_out, P_out = out["nav"], out["var"], out["nu"], out["P"]
    nis_out, nun_out, x_out, comp_out = out["nis"], out["nun"], out["x"], out["comp"]
    batch, r = drv.batch, drv.r
    x = batch.x[r]
    out_every = batch.out_every
    empty = np.empty((0, strapdown.N_OUT))
    cols = np.cumsum([0] + [m.size for m in models])
    raw_t, raw_v = batch.corrupt(r, dtheta, dv)  # the chunk at once (one compiled call)
    o = 0
    for j in range(len(t_up)):
        k0 = j * step
        mt, mv = batch.compensate(r, raw_t[k0:k0 + step], raw_v[k0:k0 + step])
        n_rec = strapdown.n_records(int(x[strapdown.K_SAMPLE]), step, out_every)
        strapdown.integrate(x, mt, mv, batch.dt, out_every, nav_out[o:o + n_rec] if n_rec else empty,
                            *batch.vert)
        drv.propagate(t_up[j], Phi_f[index[j]], Qd_f[index[j]], mt, mv)
        got = [m.measure(t_up[j], x, None, None) for m in models]
        given = [g for g in got if g is not None]
        if given and n_rec and not drv.gives_S:  # S from the filter's own P before the update
            H = np.vstack([g[1] for g in given])
            S = H @ drv.filt.P @ H.T + drv.tuning.R(scipy.linalg.block_diag(*[g[2] for g in given]))
        nu = drv.update(given) if given else None
        if given and n_rec and drv.gives_S:  # the filter's own (``NavigationFilter.S``)
            S = drv.filt.S
        drv.feed_back()
        if n_rec:  # the record at this epoch, after the feedback
            nav_out[o] = _record(x[None], nav_out[o, strapdown.O_T])[0]
            P = drv.filt.P
            var_out[o] = np.diag(P)[:errormodel.N_NAV]
            P_out[o] = P[np.ix_(judged, judged)].ravel()
            x_out[o] = drv.filt.x[judged]
            comp_out[o] = batch.compensation[r].ravel()
            nu_out[o] = nis_out[o] = nun_out[o] = np.nan
            if nu is not None:
                used = np.concatenate([np.arange(cols[a], cols[a + 1])
                                       for a, g in enumerate(got) if g is not None])
                nu_out[o, used] = nu
                i = 0
                for a, g in enumerate(got):
                    if g is not None:
                        k = len(g[0])
                        nis_out[o, a] = nu[i:i + k] @ np.linalg.solve(S[i:i + k, i:i + k], nu[i:i + k])
                        nun_out[o, a] = nu[i] / np.sqrt(S[i, i])
                        i += k
            o += 1


@njit(cache=True, nogil=True)
def _aided_kernel(x, dtheta, dv, dt, step, out_every, imu, rng, model, filt, aid, judged, vert, out):
    """Run r's aided navigation over one chunk of updates on the compiled path: the same
    steps as ``_navigate_driven`` with ``ErrorStateKF``'s arithmetic (``filters.kf_predict``,
    ``filters.kf_update``) on the run's own x and P, and the recorded aids' models
    (``measurements.measure_into``).  Per update j: corrupt, compensate and integrate a
    block of ``step`` true increments, predict with Phi[index[j]], Qd[index[j]], stack what
    the aids give (aid a measures its record row rows[a, j] of values[offsets[a]:], none
    where -1; R diagonal, rdiag[a]), update, feed back (navigation errors into the state;
    the bias blocks at fb into ``comp``; every fed-back state reset), record after the
    feedback at the output interval (state, the filter's nine navigation variances, and each
    aid's innovation of this epoch at its columns cols[a] of nu_out, NaN where it had none;
    the filter's covariance of the ``judged`` states, P_out (n_rec, k * k), its estimate of
    them, x_out (n_rec, k), and the compensation, comp_out (n_rec, 6); per aid its NIS
    nu_a^T S_aa^-1 nu_a and its first row normalised, nu / sqrt(S), nis_out and nun_out
    (n_rec, n_aids)).  imu an ``ImuRun``, model a ``Model``, filt a ``FilterRun``, aid an
    ``AidSchedule``, vert (mode, h_ref, tau), out the chunk's arrays of the run in the order
    of ``_Records.KERNEL_ORDER``."""
    Phi, Qd, index = model.Phi, model.Qd, model.index
    xf, Pf, fb_mask, fb = filt.x, filt.P, filt.fed_back, filt.fb
    kinds, rows, values, offsets = aid.kinds, aid.rows, aid.values, aid.offsets
    levers, rdiag, cols = aid.levers, aid.rdiag, aid.cols
    vert_mode, h_ref, tau_v = vert
    nav_out, var_out, nu_out, P_out, nis_out, nun_out, x_out, comp_out = out
    comp = imu.comp
    n_f = xf.shape[0]
    n_aids = kinds.shape[0]
    m_max = 0
    for a in range(n_aids):
        m_max += measurements.KIND_SIZE[kinds[a]]
    z = np.empty(m_max)
    H = np.zeros((m_max, n_f))
    r = np.empty(m_max)
    nu_fix = np.empty(nu_out.shape[1])
    nis = np.empty(n_aids)
    nun = np.empty(n_aids)
    kj = judged.shape[0]
    mt = np.empty((step, 3))
    mv = np.empty((step, 3))
    o = 0
    for j in range(index.shape[0]):
        k0 = j * step
        _measure_block(dtheta[k0:k0 + step], dv[k0:k0 + step], dt, imu, rng, mt, mv)
        ks = int(x[strapdown.K_SAMPLE])
        n_rec = (ks + step) // out_every - ks // out_every  # strapdown.n_records
        strapdown.integrate(x, mt, mv, dt, out_every, nav_out[o:o + n_rec], vert_mode, h_ref, tau_v)
        filters.kf_predict(xf, Pf, Phi[index[j]], Qd[index[j]])
        m = 0
        H[:, :] = 0.0
        for a in range(n_aids):
            k = rows[a, j]
            if k >= 0:
                size = measurements.KIND_SIZE[kinds[a]]
                measurements.measure_into(kinds[a], x, values[offsets[a] + k], levers[a], dt,
                                          z[m:m + size], H[m:m + size])
                r[m:m + size] = rdiag[a, :size]
                m += size
        nu_fix[:] = np.nan
        nis[:] = np.nan
        nun[:] = np.nan
        if m > 0:
            nu, S = filters.kf_update(xf, Pf, z[:m].copy(), H[:m].copy(), r[:m].copy())
            m = 0
            for a in range(n_aids):
                if rows[a, j] >= 0:
                    size = measurements.KIND_SIZE[kinds[a]]
                    nu_fix[cols[a]:cols[a] + size] = nu[m:m + size]
                    nu_a = nu[m:m + size].copy()
                    nis[a] = nu_a @ np.linalg.solve(S[m:m + size, m:m + size].copy(), nu_a)
                    nun[a] = nu_a[0] / np.sqrt(S[m, m])
                    m += size
        strapdown.correct_state(x, xf[errormodel.PHIN:errormodel.PHIN + 3],
                                xf[errormodel.DVN:errormodel.DVN + 3],
                                xf[errormodel.DLAT:errormodel.DLAT + 3])
        for s in range(2):
            if fb[s] >= 0:
                for i in range(3):
                    comp[s, i] += xf[fb[s] + i]
        for i in range(n_f):
            if fb_mask[i]:
                xf[i] = 0.0
        if n_rec:  # the record at this epoch, after the feedback
            row = nav_out[o]
            row[strapdown.O_LAT], row[strapdown.O_LON], row[strapdown.O_H] = (
                x[strapdown.LAT], x[strapdown.LON], x[strapdown.HGT])
            for i in range(3):
                row[strapdown.O_VN + i] = x[strapdown.VN + i]
            for i in range(4):
                row[strapdown.O_Q0 + i] = x[strapdown.Q0 + i]
            for i in range(errormodel.N_NAV):
                var_out[o, i] = Pf[i, i]
            nu_out[o] = nu_fix
            nis_out[o] = nis
            nun_out[o] = nun
            for a in range(kj):
                x_out[o, a] = xf[judged[a]]
                for b in range(kj):
                    P_out[o, a * kj + b] = Pf[judged[a], judged[b]]
            for s in range(2):
                for i in range(3):
                    comp_out[o, 3 * s + i] = comp[s, i]
            o += 1


def _imu_run(batch, r):
    """Run r's ``ImuRun`` of the batch (views: the kernels update its state in place)."""
    return ImuRun(*batch.kernel_args[r], batch.err_state[r], batch.compensation[r])


def _compiled_aids(models, t_up, tuning):
    """The arrays of ``_aided_kernel`` for a run's recorded aids at the update times t_up:
    (kinds, rows, values, offsets, levers, rdiag, cols); rdiag the filter's R (the tuning's),
    cols each aid's first column in the innovation record."""
    kinds = np.array([mod.kind for mod in models], dtype=np.int64)
    rows = np.array([mod.rows(t_up) for mod in models], dtype=np.int64).reshape(len(models), len(t_up))
    values = np.ascontiguousarray(np.concatenate([mod.values for mod in models]))
    offsets = np.cumsum([0] + [len(mod.values) for mod in models[:-1]]).astype(np.int64)
    levers = np.array([mod.lever_arm for mod in models], dtype=float).reshape(-1, 3)
    rdiag = np.zeros((len(models), 3))
    for a, mod in enumerate(models):
        rdiag[a, :mod.size] = tuning.R(np.diag(mod.R))
    cols = np.cumsum([0] + [mod.size for mod in models[:-1]]).astype(np.int64)
    return kinds, rows, values, offsets, levers, rdiag, cols


def _compiled_alignment(batch, seq, config, block, dtheta, dv, truth, aid_rngs, q_ins, rec, x_end):
    """The per-run task of the shared-gain ErrorStateKF: ``_fine_alignment`` on the
    sequence's Phi and K, against the reference velocity (and position) at every update."""
    J, m = len(seq.t), seq.H.shape[0]
    ref = np.ascontiguousarray(truth[:, [truth_cols.VN, truth_cols.VE, truth_cols.LAT,
                                         truth_cols.LON]])  # what z compares
    sig = np.array([config.velocity_sigma] * 2 + [config.position_sigma] * 2)[:m]
    fb = np.array([seq.layout_f[b].start if config.feedback_biases and b in seq.layout_f else -1
                   for b in COMPENSATED])
    Phi, K, H = (np.ascontiguousarray(a) for a in (seq.Phi, seq.K, seq.H))

    def align_run(r):
        noise = aid_rngs[r].standard_normal((J, m))
        _fine_alignment(batch.x[r], dtheta, dv, batch.dt, block, _imu_run(batch, r), batch.rngs[r],
                        Gains(Phi, K, H), References(ref, noise, sig), fb, batch.vert,
                        AlignOut(q_ins[r], rec.x_minus[r], rec.innovation[r], x_end[r]))
    return align_run


def covariance_run(trajectory, spec: ImuSpec, config: alignment.AlignmentConfig, navigate,
                   step=10.0, align="filter", layout=None, full_at=(), vertical=strapdown.HOLD,
                   tuning=filters.Tuning(), table=None):
    """Covariance analysis of the same phases; TRMS counted from the end of the alignment.

    Parameters
    ----------
    trajectory : truth.trajectory.Trajectory
    spec : sensors.imu_errors.ImuSpec
    config : estimation.alignment.AlignmentConfig
    navigate : float
        Navigation duration [s] after the alignment.
    step : float
        Covariance step [s].
    align : {"filter", "independent", "none"}
        "filter": the fine-alignment filter's closed-loop covariance, cross-covariances with
        the sensor states kept; "independent": the self-alignment attitude errors taken
        independent of the biases, as the paper's eq 48 does; "none": no initial errors.
    layout : errormodel.StateLayout, optional
    full_at : sequence of float
        Times [s, from t = 0] at which the full covariance is kept.
    vertical : ins.strapdown.VerticalChannel
    tuning : estimation.filters.Tuning
        The alignment filter's noise scales ("filter" only).
    table : truth.turntable.Schedule, optional
        The IMU's turntable, on the trajectory's time: the fine alignment's filter
        ("filter") and the navigation see the sensor errors through it (a scenario's table
        turns from the end of the coarse alignment, ``Scenario.table_schedule``).

    Returns
    -------
    (covariance.CovarianceResult of the navigation phase, alignment.FilterSequence or None)
    """
    layout = layout or errormodel.StateLayout.from_spec(spec)
    seq = None
    if align == "filter":
        seq = alignment.filter_sequence(trajectory, layout, spec,
                                        alignment.initial_covariance(layout, spec, trajectory, config),
                                        config, vertical, tuning, table=table)
        P0 = seq.P_end
    elif align == "independent":
        P0 = covariance.initial_covariance(layout, spec, covariance.independent_alignment_sigma(
            spec, trajectory.lat0, trajectory.C_bn0))
    elif align == "none":
        P0 = covariance.initial_covariance(layout, spec)
    else:
        raise ValueError(f"unknown alignment option {align!r}")
    res = covariance.analyse(trajectory, spec, navigate, step, P0=P0, layout=layout,
                             t_start=config.duration, full_at=full_at, vertical=vertical, table=table)
    return res, seq
