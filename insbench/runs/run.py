"""The align-then-navigate run: truth -> IMU errors -> coarse -> fine alignment -> free inertial.

Thin orchestration over ``ins.pipeline`` (truth stream, per-run corruption and
integration on threads), ``ins.coarse`` (the coarse methods), ``estimation.alignment``
(the fine-alignment filter and its aids) and ``estimation.covariance`` (the same phases as
a covariance analysis).

Phases on one time axis from t = 0 (``insbench.timing``): coarse window [0, coarse],
fine alignment (coarse, align], free inertial navigation (align, align + navigate].
Navigation errors and TRMS are counted from the end of the alignment.

The fine alignment and the aided navigation are the batch's navigator (``runs.navigator``:
one object per batch with the verbs ins_step, propagate, update, feed_back, record; the
compiled ES-KF or each run's filter driven through ``estimation.filters.NavigationFilter``,
chosen by the filter's declared property ``filters.runs_compiled``), one update per
interval; this module runs its phases on threads and gathers the records.
"""

from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from insbench import attitude
from insbench.estimation import alignment, covariance, errormodel, filters, measurements
from insbench.ins import coarse as coarse_alignment, pipeline, strapdown
from insbench.runs import filter_contract, navigator
from insbench.sensors.imu_errors import ImuErrors, ImuSpec
from insbench.timing import Timing, whole
from insbench.truth import gravity, trajectory as truth_cols
from insbench.truth.ideal_imu import TruthStream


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


def _coarse(batch, dtheta, dv, truth_c, config, aid_rngs, block, frames=None):
    """Coarse attitude (runs, 4) of every run from its measured increments over the window
    (from sample 0; ``frames`` the IMU's attitudes, for a gravity field)."""
    q = np.empty((batch.runs, 4))
    for r in range(batch.runs):
        mt, mv = batch.measure(r, dtheta, batch.true_dv(r, dv, 0, frames))
        if config.method == "analytic":
            C = coarse_alignment.coarse_analytic(mv.sum(axis=0), mt.sum(axis=0))
        else:
            v_ref = truth_c[:, truth_cols.VEL] + config.velocity_sigma * aid_rngs[r].standard_normal(
                truth_c[:, truth_cols.VEL].shape)
            C = coarse_alignment.coarse_inertial(mt, mv, batch.dt, truth_c[:, truth_cols.LAT],
                                                 truth_c[:, truth_cols.H], v_ref, block)
        q[r] = attitude.dcm_to_quat(C)
    return q


def each_run(workers, fn, runs):
    """fn(r) for every run r of a batch, on ``workers`` threads; on the calling thread for
    one (so that a driven filter's time limit can interrupt it: ``filter_contract``)."""
    if workers == 1 or runs == 1:
        for r in range(runs):
            fn(r)
        return
    with ThreadPoolExecutor(max_workers=workers) as pool:
        list(pool.map(fn, range(runs)))


def _check_finite(values, t, labels, phase):
    """values (runs, epochs, k): raise NumericalHealthError at the first non-finite entry."""
    bad = ~np.isfinite(values).all(axis=2)
    if bad.any():
        r, k = np.argwhere(bad)[0]
        raise covariance.NumericalHealthError(
            f"run {labels[r]}: non-finite {phase} state at t = {t[min(k, len(t) - 1)]:.1f} s")


def align_and_navigate(trajectory, spec: ImuSpec, errors: ImuErrors, imu_rngs, aid_rngs,
                       config: alignment.AlignmentConfig, timing: Timing, vertical=strapdown.HOLD,
                       workers=None, layout=None, chunk_s=600.0, run_ids=None,
                       filter_factory=filters.ErrorStateKF,
                       aids=None, navigation_aids=None, navigation_interval=1.0,
                       tuning=filters.Tuning(), table=None, contract=None, gravity_rngs=None):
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
    contract : runs.filter_contract.Contract, optional
        What a driven filter is held to (its name in messages, its time limit); default
        ``Contract.of(filter_factory)``.  A breach raises ``filter_contract.FilterBroke``.
    gravity_rngs : list of numpy.random.Generator, optional
        One per run, the gravity field's stream (``seeding.GRAVITY_STREAM``): needed when
        ``spec.gravity`` has a random part.  The field's increments join every run's true
        ones (``truth.gravity.AlongTrack``, ``pipeline.Batch.true_dv``).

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
    along = None
    if not spec.gravity.is_null:
        if spec.gravity.has_random and gravity_rngs is None:
            raise ValueError("align_and_navigate: a random gravity field needs gravity_rngs")
        along = gravity.AlongTrack(spec.gravity, trajectory, timing.align_s + timing.navigate_s,
                                   gravity_rngs or [])
    batch = pipeline.Batch(trajectory, errors, imu_rngs, dt, timing.out_every, vertical, table=table,
                           gravity=along)
    runs = batch.runs
    # coarse window: the truth at every interval is the reference of the inertial method
    ts = TruthStream(trajectory, dt, out_every=block, table=table, frames=along is not None)
    dtheta, dv, truth, frames = ts.next_with_frames(timing.coarse)
    truth_c = np.vstack([trajectory.at([0.0]), truth])
    q = _coarse(batch, dtheta, dv, truth_c, config, aid_rngs, block, frames)
    if config.heading_offset:  # C_bn <- Rz(offset) C_bn: the heading grows by the offset
        q = attitude.quat_mult(attitude.rotvec_to_quat(np.array([0.0, 0.0, config.heading_offset])), q)
    for r in range(runs):
        batch.x[r] = strapdown.initial_state(truth[-1, truth_cols.LAT], truth[-1, truth_cols.LON],
                                             truth[-1, truth_cols.H], truth[-1, truth_cols.VEL], q[r])
        batch.x[r, strapdown.K_SAMPLE] = timing.coarse
    # fine alignment: truth of the whole phase (one record per update), then one filter per run
    lay_f = seq.layout_f
    run_models = None if navigation_aids is None else [navigation_aids(r, lay_f) for r in range(runs)]
    J = timing.n_updates
    models = aids if aids is not None else alignment.measurement_models(
        lay_f, config, trajectory.lat0, trajectory.h0)
    m = sum(model.size for model in models)
    k0 = ts.k
    dtheta, dv, truth, frames = ts.next_with_frames(J * block)
    rec = AlignmentRecord(phi=np.empty((runs, J, 3)), x_minus=np.empty((runs, J, lay_f.n)),
                          innovation=np.empty((runs, J, m)))
    phase = navigator.AlignmentPhase(block, dtheta, dv, truth, aid_rngs, np.empty((runs, J, 4)), rec,
                                     k0, frames)
    labels = list(range(runs)) if run_ids is None else list(run_ids)
    nav = navigator.for_batch(filter_factory, batch, seq, P0, spec, tuning, config, phase, models,
                              aids is None, run_models,
                              contract or filter_contract.Contract.of(filter_factory), labels)
    each_run(workers, nav.align, runs)
    rec.phi[:] = attitude.attitude_error(phase.q, pipeline.true_attitude(truth, table)[None])
    truth_end = truth[-1:]
    _check_finite(np.concatenate([rec.x_minus.reshape(runs, -1), batch.x], axis=1)[:, None], truth_end[:, truth_cols.T], labels, "alignment")
    nav_end = navigator.nav_record(batch.x, truth_end[0, truth_cols.T])[:, None]
    # the filter at the end of the alignment, for the consistency checks
    judged = errormodel.judged_states(lay_f)
    align_end = dict(align_x=np.array([nav.filter_x(r)[judged] for r in range(runs)]),
                     align_P=np.array([nav.filter_P(r)[np.ix_(judged, judged)] for r in range(runs)]),
                     align_comp=batch.compensation.reshape(runs, 6).copy(),
                     judged=judged, judged_blocks=tuple(b for b in errormodel.JUDGED_BLOCKS if b in lay_f),
                     imu_errors=batch.errors)
    ts.out_every = timing.out_every
    if run_models is not None:
        res = _aided(trajectory, layout, spec, timing, vertical, batch, ts, nav, run_models, seq,
                     rec, truth_end, nav_end, navigation_interval, chunk_s, workers, labels, tuning)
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


def _aided(trajectory, layout, spec, timing, vertical, batch, ts, nav, run_models, seq, rec,
           truth_end, nav_end, interval, chunk_s, workers, labels, tuning):
    """The aided navigation phase: per update interval, every run integrates its block, its
    filter predicts (Phi, Qd of the interval, shared: along the truth), asks its models and
    updates, and feeds back; records at the output interval after the feedback (``nav``, a
    ``navigator`` of the batch: ``navigate`` a chunk of updates at a time)."""
    step = whole(interval, timing.dt, "navigation_interval", "IMU samples")
    if timing.out_every % step:
        raise ValueError("aided navigation: the output interval must be a whole number of "
                         "navigation intervals")
    n_up = whole(timing.navigate_s, interval, "navigation duration", "navigation intervals", zero=True)
    runs, idx = batch.runs, seq.idx
    nav.start_navigation()
    n_nu, n_aids = sum(m.size for m in run_models[0]), len(run_models[0])
    judged = errormodel.judged_states(seq.layout_f)
    kj = len(judged)
    P = [nav.filter_P(r) for r in range(runs)]
    truths = [truth_end]
    store = navigator.Records(
        runs, dict(nav=strapdown.N_OUT, var=errormodel.N_NAV, nu=n_nu, P=kj * kj, x=kj, comp=6,
                   nis=n_aids, nun=n_aids),
        first=dict(nav=nav_end, var=np.array([np.diag(p)[:errormodel.N_NAV] for p in P])[:, None],
                   nu=np.full((runs, 1, n_nu), np.nan),
                   P=np.array([p[np.ix_(judged, judged)].ravel() for p in P])[:, None],
                   x=np.array([nav.filter_x(r)[judged] for r in range(runs)])[:, None],
                   comp=batch.compensation.reshape(runs, 1, 6).copy(),
                   nis=np.full((runs, 1, n_aids), np.nan), nun=np.full((runs, 1, n_aids), np.nan)))
    for k, n, Phi_f, Qd_f, index in _truth_models(trajectory, layout, spec, n_up, interval,
                                                  timing.align_s, vertical, chunk_s, idx, tuning,
                                                  nav.own_model):
        k0 = ts.k
        dtheta, dv, truth, frames = ts.next_with_frames(n * step)
        t_up = timing.align_s + interval * (k + 1 + np.arange(n))
        chunk = navigator.Chunk(t_up, Phi_f, Qd_f, index, step, dtheta, dv, store.chunk(len(truth)),
                                k0, frames)
        each_run(workers, lambda r: nav.navigate(r, chunk, labels), runs)
        _check_finite(chunk.out["nav"], truth[:, truth_cols.T], labels, "navigation")
        truths.append(truth)
    r = store.joined()
    return RunResult(truth=np.concatenate(truths), nav=r["nav"], seq=seq, imu_errors=batch.errors,
                     align=rec, nav_var=r["var"], nav_innovation=r["nu"],
                     innovation_names=measurements.innovation_names(run_models[0]),
                     nav_P=r["P"], nav_nis=r["nis"], nav_nun=r["nun"], judged=judged,
                     judged_blocks=tuple(b for b in errormodel.JUDGED_BLOCKS if b in seq.layout_f),
                     nav_x=r["x"], nav_comp=r["comp"])


def _truth_models(trajectory, layout, spec, n_up, interval, t_start, vertical, chunk_s, idx, tuning,
                  own):
    """Yield (k, n, Phi_f, Qd_f, index) for the aided navigation's chunks of n updates from
    update k: the filter's Phi and Q_d along the truth (``NAVIGATION_DISCRETISATION``, the
    tuning's Q_d) at the filter's states ``idx``, each update's index into them; with
    ``own`` (a filter that takes its model at its own INS on the compiled path) none: empty
    models, nothing computed along the truth."""
    if own:
        n_f, per = len(idx), max(1, int(chunk_s / interval))
        for k in range(0, n_up, per):
            n = min(per, n_up - k)
            yield k, n, np.empty((0, n_f, n_f)), np.empty((0, n_f, n_f)), np.zeros(n, dtype=np.int64)
        return
    for k, kin, Phi, Qd, index in covariance.steps(
            trajectory, layout, spec, n_up, interval, t_start, vertical,
            chunk_samples=max(1, int(chunk_s / interval)) * max(1, int(round(interval / 0.1))),
            method=filters.NAVIGATION_DISCRETISATION):
        yield (k, len(kin), np.ascontiguousarray(Phi[:, idx][:, :, idx]),
               np.ascontiguousarray(tuning.Qd(Qd[:, idx][:, :, idx])), index)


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
