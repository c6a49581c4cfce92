"""The navigator: one batch's INS and filters, stepped with the verbs of a navigation engine.

For each run r of a batch the navigator holds the strapdown state (``pipeline.Batch.x[r]``,
with its IMU error state and bias compensation) and the run's filter, and steps them one
update interval at a time with the verbs of KF-GINS's ``GIEngine``:

=============  ===============================================================================
``ins_step``   (addImuData, insPropagation) corrupt a block of true increments, take off the
               bias compensation, integrate them (records at the output interval)
``propagate``  (EKFPredict) the filter's prediction over the interval, Phi and Qd
``update``     (gnssUpdate ..., EKFUpdate) every aid's (z, H, R) at the epoch, stacked, one
               update; the innovation and its covariance S for the records
``feed_back``  (stateFeedback) the navigation errors into the strapdown state, the bias
               blocks into the IMU compensation, the fed-back states reset
``record``     the epoch's records, after the feedback
=============  ===============================================================================

A phase is these verbs in a loop over its updates: ``align(r)`` the fine alignment,
``navigate(r, chunk)`` one chunk of the aided navigation.  Two implementations of the same
verbs, chosen in one place (``for_batch``) by one declared property of the filter class
(``filters.runs_compiled``) and of the aids' models (``MeasurementModel.compiled``):

- ``CompiledNavigator``: ``ErrorStateKF``'s arithmetic compiled; its verbs are compiled
  functions of the same names and ``_align_kernel``, ``_navigate_kernel`` their loops.  In
  the alignment the gains are shared over the batch (the filter's P and K along the truth,
  ``alignment.filter_sequence``): each run updates its state alone.
- ``DrivenNavigator``: each run's filter object driven through
  ``filters.NavigationFilter`` (the verbs are the methods of its ``RunDriver``).

For the ES-KF both do the same arithmetic (``tests/estimation/test_filters.py``).  The aided
navigation's records go into one store (``Records``); the tuning's scales are applied by
``filters.Tuning`` (``Qd`` by the caller, ``R`` here) and nowhere else.
"""

from collections import namedtuple

import numpy as np
from numba import njit
import scipy.linalg

from insbench.estimation import covariance, errormodel, filters, measurements
from insbench.ins import strapdown
from insbench.sensors import imu_errors
from insbench.truth import trajectory as truth_cols


#: the compiled loops' arguments in named groups (numba takes named tuples of arrays):
#: one run's IMU error kernel (``imu_errors.kernel_args``: K (2, 3, 3), b dt (2, 3), coef
#: (2, 5, 3)), its error state and its bias compensation (2, 3) (``pipeline.Batch``)
ImuRun = namedtuple("ImuRun", "K_err b_err coef err_state comp")
#: the filter's model of a chunk of intervals: Phi, Qd (k, n, n) along the truth and each
#: interval's index (the truth-linearised ES-KF), or ``own`` True: each interval's model at the
#: run's own INS (``filters.model_at_estimate`` of ``estimate``, a ``filters.EstimateModel``;
#: the realizable ES-KF, Phi and Qd then empty)
Model = namedtuple("Model", "Phi Qd index estimate own")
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
#: the fine alignment phase of a batch: ``block`` IMU samples per update, the true
#: increments (J * block, 3) and the truth at each update (J, 10) (``TruthStream``), per run
#: its aiding Generator, and the records it fills: q (runs, J, 4) the INS attitude after each
#: feedback, rec the ``run.AlignmentRecord`` (x_minus, innovation); k0 the phase's first
#: sample and frames the IMU's attitudes at its samples (a gravity field's, else None:
#: ``pipeline.Batch.true_dv``)
AlignmentPhase = namedtuple("AlignmentPhase", "block dtheta dv truth rngs q rec k0 frames")
#: one chunk of the aided navigation: the update times t_up (k,), the filter's Phi and Qd
#: (the tuning's) and each update's index into them, ``step`` IMU samples per update, the
#: true increments (k * step, 3) and the ``Records`` chunk the runs fill (``Records.chunk``);
#: k0 and frames as the ``AlignmentPhase``'s
Chunk = namedtuple("Chunk", "t_up Phi Qd index step dtheta dv out k0 frames")

#: the ``Model.estimate`` of a truth-linearised chunk (unused; its types a real one's, so the
#: kernel compiles once)
_NO_MODEL = filters.EstimateModel(np.full(len(errormodel.MODEL_BLOCKS), -1, dtype=np.int64), np.ones((2, 3)),
                                  np.zeros((2, 3)), np.zeros((2, 3)), 0, 1.0, 1.0)

#: the sensor blocks whose fed-back estimate compensates the IMU: Batch.compensation rows
COMPENSATED = ("b_g", "b_a")


def for_batch(filter_factory, batch, seq, P0, spec, tuning, config, phase, models, references,
              run_models, contract, run_ids):
    """The navigator of a batch: compiled where the filter class runs compiled
    (``filters.runs_compiled``), the alignment measures the ``references`` of ``config``
    (the shared gains assume them at every update) and every navigation aid's model is
    compiled (``MeasurementModel.compiled``; a model of the user's is asked through
    ``measure``), else driven, each run's filter held to ``contract``
    (``filter_contract.Contract``; run_ids (runs,) the runs' numbers, for its messages).
    ``models``: the fine alignment's models in the filter's layout; ``run_models``: per run
    its navigation aids' models (None: free inertial after the alignment)."""
    compiled = (filters.runs_compiled(filter_factory) and references and (
        run_models is None or all(mod.compiled for models_r in run_models for mod in models_r)))
    estimate = None
    if compiled:
        if filters.linearisation(filter_factory) == filters.AT_ESTIMATE:
            mode, _, tau = batch.vert
            estimate = filters.estimate_model(seq.layout_f, spec, strapdown.VerticalChannel(mode, tau),
                                              tuning.process_noise_scale)
    P0_f = P0[np.ix_(seq.idx, seq.idx)]
    if compiled:
        return CompiledNavigator(batch, seq, tuning, config, phase, run_models, estimate, P0_f)
    held = [contract.for_run(i) for i in run_ids]
    return DrivenNavigator(batch, seq, [(c.construct(filter_factory, seq.layout_f, P0_f, seq.fed_back), c)
                                        for c in held], spec, tuning, phase, models, run_models)


def nav_record(x, t):
    """A navigation record (runs, N_OUT) of the current states x (runs, N_STATE), in
    ``strapdown.OUT_COLUMNS`` order."""
    return np.column_stack([np.full(x.shape[0], t), x[:, strapdown.LAT], x[:, strapdown.LON],
                            x[:, strapdown.HGT], x[:, strapdown.V], x[:, strapdown.Q]])


class Records:
    """The aided navigation's per-run record store: for each field (``fields``: name ->
    width) one array (runs, epochs, width), the record at the end of the alignment
    (``first``) then a chunk of epochs at a time (``chunk``: the new arrays, filled in
    place by the navigator), joined in time at the end (``joined``).  The fields: ``nav``
    the INS record (``strapdown.OUT_COLUMNS``), ``var`` the filter's variances of the nine
    navigation errors, ``nu`` the innovations (NaN where no aid measured), ``P`` and ``x``
    the filter's covariance and estimate of the judged states, ``comp`` the IMU
    compensation, ``nis`` and ``nun`` per aid its NIS and first normalised innovation."""

    #: the fields in the order of ``_navigate_kernel``'s output arguments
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


def _bias_slots(layout, fed_back):
    """fb (2,) int64: the first slot in ``layout`` of each ``COMPENSATED`` block that is fed
    back (fed_back (n,) bool, ``FilterSequence.fed_back``), else -1."""
    return np.array([layout[b].start if b in layout and fed_back[layout[b].start] else -1
                     for b in COMPENSATED], dtype=np.int64)


# --- the compiled verbs ---------------------------------------------------------------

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
def ins_step(x, dtheta, dv, dt, imu, rng, mt, mv, out_every, out, vert):
    """The INS over one update interval: the block of true increments dtheta, dv (n, 3)
    measured (``_measure_block`` into mt, mv) and integrated into x, records at the output
    interval into out (``strapdown.integrate``); vert (mode, h_ref, tau)."""
    vert_mode, h_ref, tau_v = vert
    _measure_block(dtheta, dv, dt, imu, rng, mt, mv)
    strapdown.integrate(x, mt, mv, dt, out_every, out, vert_mode, h_ref, tau_v)


@njit(cache=True, nogil=True)
def feed_back(x, xf, comp, fb, fed_back):
    """The filter state xf (n_f,) into the INS: its navigation errors corrected in the
    strapdown state x (``strapdown.correct_state``), the bias blocks at fb (2,) (-1: none)
    added to the compensation comp (2, 3), the states ``fed_back`` (n_f,) bool reset."""
    strapdown.correct_state(x, xf[errormodel.PHIN:errormodel.PHIN + 3],
                            xf[errormodel.DVN:errormodel.DVN + 3],
                            xf[errormodel.DLAT:errormodel.DLAT + 3])
    for s in range(2):
        if fb[s] >= 0:
            for i in range(3):
                comp[s, i] += xf[fb[s] + i]
    for i in range(xf.shape[0]):
        if fed_back[i]:
            xf[i] = 0.0


@njit(cache=True, nogil=True)
def reference_z(x, j, H, refs, z):
    """z <- the fine alignment's measurement at update j, INS - reference (the
    ``ReferenceVelocity`` and ``ReferencePosition`` models: reference = truth ref[j] =
    (v_N, v_E, lat, lon) plus sig * noise[j], the position in metres by H's scale); refs
    ``References``."""
    ref, noise, sig = refs.ref, refs.noise, refs.sig
    z[0] = x[strapdown.VN] - ref[j, 0] - sig[0] * noise[j, 0]
    z[1] = x[strapdown.VE] - ref[j, 1] - sig[1] * noise[j, 1]
    if z.shape[0] > 2:
        z[2] = (x[strapdown.LAT] - ref[j, 2]) * H[2, errormodel.DLAT] - sig[2] * noise[j, 2]
        z[3] = (x[strapdown.LON] - ref[j, 3]) * H[3, errormodel.DLON] - sig[3] * noise[j, 3]


@njit(cache=True, nogil=True)
def update_shared(x, x_hat, j, gains, refs, z):
    """The shared-gain alignment's update j of the state x_hat alone: z = INS - reference
    (``reference_z``), x_hat += K[j] (z - H x_hat).  Returns the innovation."""
    reference_z(x, j, gains.H, refs, z)
    nu = z - gains.H @ x_hat
    x_hat[:] = x_hat + gains.K[j] @ nu
    return nu


@njit(cache=True, nogil=True)
def update(x, xf, Pf, j, dt, aid, z, H, r, nu_fix, nis, nun):
    """Every recorded aid's update at epoch j on the ES-KF (xf, Pf) in place: aid a measures
    its record row rows[a, j] of values[offsets[a]:] (none where -1;
    ``measurements.measure_into``, R diagonal: rdiag[a]), stacked into z, H, r, one
    ``filters.kf_update``.  For the records: nu_fix <- each aid's innovation at its columns
    cols[a], nis[a] <- nu_a^T S_aa^-1 nu_a and nun[a] <- nu_a[0] / sqrt(S_aa[0, 0]) (NaN where
    the aid gave nothing).  aid an ``AidSchedule``."""
    kinds, rows, values, offsets = aid.kinds, aid.rows, aid.values, aid.offsets
    n_aids = kinds.shape[0]
    m = 0
    H[:, :] = 0.0
    for a in range(n_aids):
        k = rows[a, j]
        if k >= 0:
            size = measurements.KIND_SIZE[kinds[a]]
            measurements.measure_into(kinds[a], x, values[offsets[a] + k], aid.levers[a], dt,
                                      z[m:m + size], H[m:m + size])
            r[m:m + size] = aid.rdiag[a, :size]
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
                nu_fix[aid.cols[a]:aid.cols[a] + size] = nu[m:m + size]
                nu_a = nu[m:m + size].copy().reshape(1, size)
                w = np.empty((1, size))
                filters.cholesky_solve_rows(S[m:m + size, m:m + size].copy(), nu_a, w)
                nis[a] = nu_a[0] @ w[0]  # nu_a^T S_aa^-1 nu_a
                nun[a] = nu[m] / np.sqrt(S[m, m])
                m += size


@njit(cache=True, nogil=True)
def record(o, x, xf, Pf, comp, judged, nu_fix, nis, nun, out):
    """The aided navigation's records at row o (after the feedback): the INS record (its
    time already written by ``strapdown.integrate``), the filter's nine navigation variances,
    each aid's innovation, NIS and normalised innovation, the filter's covariance (k * k)
    and estimate of the ``judged`` states (k,), the compensation (6,); out the run's chunk
    arrays in the order of ``Records.KERNEL_ORDER``."""
    nav_out, var_out, nu_out, P_out, nis_out, nun_out, x_out, comp_out = out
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
    kj = judged.shape[0]
    for a in range(kj):
        x_out[o, a] = xf[judged[a]]
        for b in range(kj):
            P_out[o, a * kj + b] = Pf[judged[a], judged[b]]
    for s in range(2):
        for i in range(3):
            comp_out[o, 3 * s + i] = comp[s, i]


@njit(cache=True, nogil=True)
def _align_kernel(x, dtheta, dv, dt, block, imu, rng, gains, refs, fb, fed_back, vert, out_):
    """Closed-loop fine alignment of one run with shared gains (``filters.ErrorStateKF``'s
    predict, update and feedback on its state alone): per update j ``ins_step``, x_hat <-
    Phi[j] x_hat, ``update_shared``, ``feed_back`` (the navigation states and the bias blocks
    at fb: ``fed_back``), the records; x_end (n_f,) <- the filter state at the end (what
    aided navigation carries on from).  imu an ``ImuRun``, gains ``Gains``, refs
    ``References``, vert (mode, h_ref, tau), out_ an ``AlignOut``."""
    Phi = gains.Phi
    q_out, x_minus_out, nu_out, x_end = out_.q, out_.x_minus, out_.innovation, out_.x_end
    n_f = Phi.shape[1]
    mt = np.empty((block, 3))
    mv = np.empty((block, 3))
    out = np.empty((1, strapdown.N_OUT))
    x_hat = np.zeros(n_f)
    z = np.empty(gains.H.shape[0])
    for j in range(Phi.shape[0]):
        k0 = j * block
        ins_step(x, dtheta[k0:k0 + block], dv[k0:k0 + block], dt, imu, rng, mt, mv, block, out, vert)
        x_hat[:] = Phi[j] @ x_hat  # propagate
        x_minus_out[j] = x_hat
        nu_out[j] = update_shared(x, x_hat, j, gains, refs, z)
        feed_back(x, x_hat, imu.comp, fb, fed_back)
        q_out[j] = x[strapdown.Q0:strapdown.Q0 + 4]
    x_end[:] = x_hat


@njit(cache=True, nogil=True)
def _align_estimate_kernel(x, dtheta, dv, dt, block, imu, rng, estimate, H, r, refs, filt, vert, out_):
    """Closed-loop fine alignment of one run with the realizable ES-KF (``filters.ErrorStateKF``:
    its own P, its model at its own INS): per update j ``ins_step``, the model over the
    interval at the INS (``filters.model_at_estimate`` of ``estimate``), ``filters.kf_predict``,
    the references' z (``reference_z``) with H (m, n_f) and R = diag(r) (m,),
    ``filters.kf_update``, ``feed_back``, the records; filt (a ``FilterRun``) holds the
    run's x and P, updated in place (what aided navigation carries on from); out_ an
    ``AlignOut`` (its x_end the state at the end)."""
    q_out, x_minus_out, nu_out, x_end = out_.q, out_.x_minus, out_.innovation, out_.x_end
    xf, Pf = filt.x, filt.P
    n_f = xf.shape[0]
    mt = np.empty((block, 3))
    mv = np.empty((block, 3))
    out = np.empty((1, strapdown.N_OUT))
    Phi = np.empty((n_f, n_f))
    Qd = np.empty((n_f, n_f))
    x_start = x.copy()
    z = np.empty(H.shape[0])
    for j in range(q_out.shape[0]):
        k0 = j * block
        x_start[:] = x
        ins_step(x, dtheta[k0:k0 + block], dv[k0:k0 + block], dt, imu, rng, mt, mv, block, out, vert)
        filters.model_at_estimate(estimate, x_start, x, mt, mv, dt, xf, Phi, Qd)  # propagate
        filters.kf_predict(xf, Pf, Phi, Qd)
        x_minus_out[j] = xf
        reference_z(x, j, H, refs, z)
        nu, _ = filters.kf_update(xf, Pf, z.copy(), H, r)  # update
        nu_out[j] = nu
        feed_back(x, xf, imu.comp, filt.fb, filt.fed_back)
        q_out[j] = x[strapdown.Q0:strapdown.Q0 + 4]
    x_end[:] = xf


@njit(cache=True, nogil=True)
def _navigate_kernel(x, dtheta, dv, dt, step, out_every, imu, rng, model, filt, aid, judged, vert,
                     out):
    """Run r's aided navigation over one chunk of updates on the compiled path, the same
    verbs as ``DrivenNavigator.navigate`` with ``ErrorStateKF``'s arithmetic on the run's own
    x and P: per update j ``ins_step``, ``filters.kf_predict`` with Phi[index[j]],
    Qd[index[j]], ``update``, ``feed_back``, ``record`` at the output interval.  imu an
    ``ImuRun``, model a ``Model``, filt a ``FilterRun``, aid an ``AidSchedule``, vert (mode,
    h_ref, tau), out the chunk's arrays of the run in the order of ``Records.KERNEL_ORDER``."""
    Phi, Qd, index = model.Phi, model.Qd, model.index
    xf, Pf = filt.x, filt.P
    n_f = xf.shape[0]
    Phi_j = np.empty((n_f, n_f))  # the interval's model at the INS (``model.own``)
    Qd_j = np.empty((n_f, n_f))
    x_start = x.copy()
    nav_out = out[0]
    n_aids = aid.kinds.shape[0]
    m_max = 0
    for a in range(n_aids):
        m_max += measurements.KIND_SIZE[aid.kinds[a]]
    z = np.empty(m_max)
    H = np.zeros((m_max, xf.shape[0]))
    r = np.empty(m_max)
    nu_fix = np.empty(out[2].shape[1])
    nis = np.empty(n_aids)
    nun = np.empty(n_aids)
    mt = np.empty((step, 3))
    mv = np.empty((step, 3))
    o = 0 * step  # the record row (computed: a literal 0 would compile ``record`` twice)
    for j in range(index.shape[0]):
        k0 = j * step
        ks = int(x[strapdown.K_SAMPLE])
        n_rec = (ks + step) // out_every - ks // out_every  # strapdown.n_records
        x_start[:] = x
        ins_step(x, dtheta[k0:k0 + step], dv[k0:k0 + step], dt, imu, rng, mt, mv, out_every,
                 nav_out[o:o + n_rec], vert)
        if model.own:  # propagate
            filters.model_at_estimate(model.estimate, x_start, x, mt, mv, dt, xf, Phi_j, Qd_j)
            filters.kf_predict(xf, Pf, Phi_j, Qd_j)
        else:
            filters.kf_predict(xf, Pf, Phi[index[j]], Qd[index[j]])
        update(x, xf, Pf, j, dt, aid, z, H, r, nu_fix, nis, nun)
        feed_back(x, xf, imu.comp, filt.fb, filt.fed_back)
        if n_rec:
            record(o, x, xf, Pf, imu.comp, judged, nu_fix, nis, nun, out)
            o += 1


# --- the two navigators ---------------------------------------------------------------

class CompiledNavigator:
    """The batch's ES-KF compiled (see the module's docstring).  Truth-linearised
    (``estimate`` None, ``filters.TruthLinearisedKF``): the alignment's shared gains
    (``seq``), then per run its own x and P through the aided navigation with the truth's
    Phi and Qd.  Realizable (``estimate`` the filter's ``filters.EstimateModel``,
    ``filters.ErrorStateKF``): per run its own x and P from the start of the fine alignment,
    its model at its own INS in every interval of both phases."""

    compiled = True

    def __init__(self, batch, seq, tuning, config, phase, run_models, estimate=None, P0_f=None):
        """estimate: the realizable filter's ``filters.EstimateModel`` (None: truth-linearised),
        P0_f (n_f, n_f) its covariance at the start of the fine alignment."""
        self.batch, self.seq, self.tuning, self.phase = batch, seq, tuning, phase
        self.run_models, self.estimate = run_models, estimate
        J, m = len(seq.t), seq.H.shape[0]
        self.x = np.zeros((batch.runs, seq.layout_f.n))  # each run's filter state
        # each run's P: the realizable filter's from the start of the fine alignment, the
        # shared-gain one's from the alignment's shared one (``start_navigation``)
        self.P = None if estimate is None else np.array([P0_f] * batch.runs, dtype=float)
        self.gains = Gains(*(np.ascontiguousarray(a) for a in (seq.Phi, seq.K, seq.H)))
        self.r = np.ascontiguousarray(tuning.R(np.diag(seq.R)))
        self.ref = np.ascontiguousarray(phase.truth[:, [truth_cols.VN, truth_cols.VE,
                                                        truth_cols.LAT, truth_cols.LON]])
        self.sig = np.array([config.velocity_sigma] * 2 + [config.position_sigma] * 2)[:m]
        # the states fed back after each update, both phases (the config's feedback_biases)
        self.fed_back = np.asarray(seq.fed_back, dtype=bool)
        self.fb = _bias_slots(seq.layout_f, self.fed_back)
        self.shape = (J, m)
        self.judged = errormodel.judged_states(seq.layout_f)
        # each run's recorded aids, fixed over the navigation (the rows per chunk: ``navigate``)
        self.aids = None if run_models is None else [_compiled_aids(mods, tuning) for mods in run_models]

    @property
    def own_model(self):
        """Whether each run's model is its own (the realizable ES-KF), so the navigation
        needs no Phi and Qd along the truth."""
        return self.estimate is not None

    def imu_run(self, r):
        """Run r's ``ImuRun`` of the batch (views: the kernels update its state in place)."""
        b = self.batch
        return ImuRun(*b.kernel_args[r], b.err_state[r], b.compensation[r])

    def align(self, r):
        """Run r's fine alignment (``_align_kernel``) against the references of the config."""
        b, ph = self.batch, self.phase
        noise = ph.rngs[r].standard_normal(self.shape)
        refs = References(self.ref, noise, self.sig)
        out = AlignOut(ph.q[r], ph.rec.x_minus[r], ph.rec.innovation[r], self.x[r])
        dv = b.true_dv(r, ph.dv, ph.k0, ph.frames)
        if self.own_model:
            try:
                _align_estimate_kernel(b.x[r], ph.dtheta, dv, b.dt, ph.block, self.imu_run(r), b.rngs[r],
                                       self.estimate, self.gains.H, self.r, refs,
                                       FilterRun(self.x[r], self.P[r], self.fed_back, self.fb), b.vert, out)
            except np.linalg.LinAlgError:  # S not finite (a non-finite state): the run's records
                ph.rec.x_minus[r] = np.nan  # say so, and the phase's check names the run
            return
        _align_kernel(b.x[r], ph.dtheta, dv, b.dt, ph.block, self.imu_run(r), b.rngs[r],
                      self.gains, refs, self.fb, self.fed_back, b.vert, out)

    def filter_x(self, r):
        return self.x[r]

    def filter_P(self, r):
        return self.seq.P_f_end if self.P is None else self.P[r]

    def start_navigation(self):
        """Each run carries on with its covariance at the end of the alignment (the
        shared-gain filter's: the alignment's shared one)."""
        if not self.own_model:
            self.P = np.array([np.array(self.seq.P_f_end) for _ in range(self.batch.runs)])

    def navigate(self, r, chunk, labels):
        """Run r's chunk of aided navigation (``_navigate_kernel``)."""
        b = self.batch
        try:
            _navigate_kernel(b.x[r], chunk.dtheta, b.true_dv(r, chunk.dv, chunk.k0, chunk.frames),
                             b.dt, chunk.step, b.out_every,
                             self.imu_run(r), b.rngs[r],
                             Model(chunk.Phi, chunk.Qd, chunk.index, self.estimate if self.own_model else _NO_MODEL,
                                   self.own_model),
                             FilterRun(self.x[r], self.P[r], self.fed_back, self.fb),
                             _schedule(self.aids[r], self.run_models[r], chunk.t_up), self.judged, b.vert,
                             tuple(chunk.out[f][r] for f in Records.KERNEL_ORDER))
        except np.linalg.LinAlgError as e:  # S = H P H^T + R not finite
            raise covariance.NumericalHealthError(
                f"run {labels[r]}: the filter's covariance is no longer finite in navigation "
                f"between t = {chunk.t_up[0]:.1f} and {chunk.t_up[-1]:.1f} s ({e})") from None


def _compiled_aids(models, tuning):
    """The ``AidSchedule`` arrays of a run's recorded aids but their rows (``_schedule``):
    (kinds, values, offsets, levers, rdiag, cols); rdiag the filter's R (the tuning's), cols
    each aid's first column in the innovation record."""
    kinds = np.array([mod.kind for mod in models], dtype=np.int64)
    values = np.ascontiguousarray(np.concatenate([mod.values for mod in models]))
    offsets = np.cumsum([0] + [len(mod.values) for mod in models[:-1]]).astype(np.int64)
    levers = np.array([mod.lever_arm for mod in models], dtype=float).reshape(-1, 3)
    rdiag = np.zeros((len(models), 3))
    for a, mod in enumerate(models):
        rdiag[a, :mod.size] = tuning.R(np.diag(mod.R))
    cols = np.cumsum([0] + [mod.size for mod in models[:-1]]).astype(np.int64)
    return kinds, values, offsets, levers, rdiag, cols


def _schedule(arrays, models, t_up):
    """The ``AidSchedule`` of a run's recorded aids at the update times t_up: each aid's
    record row at each (``_Recorded.rows``, -1: none) with the run's ``_compiled_aids``."""
    kinds, values, offsets, levers, rdiag, cols = arrays
    rows = np.array([mod.rows(t_up) for mod in models], dtype=np.int64).reshape(len(models), len(t_up))
    return AidSchedule(kinds, rows, values, offsets, levers, rdiag, cols)


def given_columns(models, got):
    """(m,) bool: the innovation columns of the models that gave a measurement (got: each
    model's answer, None where it gave nothing), in the order the update stacks them."""
    return np.concatenate([np.full(m.size, g is not None) for m, g in zip(models, got)])


class RunDriver:
    """Drives run r's filter through the interface (``filters.NavigationFilter``), the verbs
    as methods, every call held to the contract (``filter_contract.RunContract``: bounded in
    time, its results and the filter's x and P checked after each verb, P in full at each
    record).  ``propagate`` hands the filter an ``Interval`` only if it overrides
    ``propagate`` (else ``predict(Phi, Qd)``: nothing else to build); ``update`` stacks what
    the models gave (R block-diagonal, the tuning's: ``Tuning.R``); ``feed_back`` applies
    ``feedback()``.  ``x`` and ``P``: the filter's, as checked after the last verb."""

    def __init__(self, batch, r, filt, spec_f, tuning, contract):
        self.batch, self.r, self.filt, self.contract = batch, r, filt, contract
        self.spec_f, self.tuning = spec_f, tuning
        self.total = type(filt).propagate is not filters.NavigationFilter.propagate
        mode, h_ref, tau = batch.vert
        self.vertical, self.h_ref = strapdown.VerticalChannel(mode, tau), h_ref
        self.x_start = batch.x[r].copy()
        self.slots = [(s, filt.layout[name]) for s, name in enumerate(COMPENSATED)
                      if name in filt.layout]
        self.gives_S = filters.gives_S(filt)
        # the filter's model at its own INS (``Interval.model_at``), built once
        self.model = (filters.estimate_model(filt.layout, spec_f, self.vertical, tuning.process_noise_scale)
                      if self.total else None)
        self.x, self.P = contract.state(filt, "construction", None)

    def ins_step(self, raw_t, raw_v, k0, n, out_every, out):
        """Samples k0 .. k0 + n of the run's corrupted increments compensated and integrated,
        records at the output interval into out (enough rows); returns (mt, mv, records)."""
        b, x = self.batch, self.batch.x[self.r]
        mt, mv = b.compensate(self.r, raw_t[k0:k0 + n], raw_v[k0:k0 + n])
        n_rec = strapdown.n_records(int(x[strapdown.K_SAMPLE]), n, out_every)
        strapdown.integrate(x, mt, mv, b.dt, out_every, out[:n_rec], *b.vert)
        return mt, mv, n_rec

    def propagate(self, t, Phi, Qd, mt, mv):
        x, c = self.batch.x[self.r], self.contract
        if self.total:
            c.call("propagate", t, self.filt.propagate, filters.Interval(
                t, self.batch.dt, Phi, Qd, self.x_start, x.copy(), mt, mv, self.filt.layout,
                self.spec_f, self.vertical, self.h_ref, self.tuning.process_noise_scale, self.model))
            self.x, self.P = c.state(self.filt, "propagate", t)
        else:
            c.call("predict", t, self.filt.predict, Phi, Qd)
            self.x, self.P = c.state(self.filt, "predict", t)

    def update(self, given, t, with_S=False):
        """given: the models' (z, H, R) at this epoch (None left out).  Returns the
        innovation (None without a measurement) and, ``with_S``, its covariance: the
        filter's own (``NavigationFilter.S``) where it gives one, else H P H^T + R from
        its P before the update."""
        if not given:
            return None, None
        c, S = self.contract, None
        if len(given) == 1:
            z, H, R = given[0]
        else:
            z, H, R = (np.concatenate([g[0] for g in given]), np.vstack([g[1] for g in given]),
                       scipy.linalg.block_diag(*[g[2] for g in given]))
        R = self.tuning.R(R)
        if with_S and not self.gives_S:
            S = H @ self.P @ H.T + R
        nu = c.innovation(c.call("update", t, self.filt.update, z, H, R), len(z), t)
        self.x, self.P = c.state(self.filt, "update", t)
        if with_S and self.gives_S:
            S = c.innovation_covariance(c.call("S", t, getattr, self.filt, "S"), len(z), t)
        return nu, S

    def feed_back(self, t):
        """The filter's ``feedback()`` into the run: navigation errors out of the strapdown
        state, the bias blocks into the IMU compensation."""
        b, c = self.batch, self.contract
        fb = c.correction(c.call("feedback", t, self.filt.feedback), t)
        self.x, self.P = c.state(self.filt, "feedback", t)
        strapdown.correct_state(b.x[self.r], fb[errormodel.ATT], fb[errormodel.VEL], fb[errormodel.POS])
        for s, block in self.slots:
            b.compensation[self.r, s] += fb[block]
        if self.total:
            self.x_start[:] = b.x[self.r]

    def checked_P(self, t):
        """The filter's P now, checked in full (symmetric, positive semi-definite)."""
        self.P = self.contract.covariance(self.filt, "feedback", t)
        return self.P

    def record(self, o, t, out, judged, models, got, nu, S):
        """The aided navigation's records at row o of the run's chunk (out: by field of
        ``Records``), after the feedback at t; got: each model's answer (None where it gave
        nothing), nu and S the update's (None: no update)."""
        x, P = self.batch.x[self.r], self.checked_P(t)
        out["nav"][o] = nav_record(x[None], out["nav"][o, strapdown.O_T])[0]
        out["var"][o] = np.diag(P)[:errormodel.N_NAV]
        out["P"][o] = P[np.ix_(judged, judged)].ravel()
        out["x"][o] = self.x[judged]
        out["comp"][o] = self.batch.compensation[self.r].ravel()
        out["nu"][o] = out["nis"][o] = out["nun"][o] = np.nan
        if nu is None:
            return
        out["nu"][o, given_columns(models, got)] = nu
        i = 0
        for a, g in enumerate(got):
            if g is not None:
                k = len(g[0])
                out["nis"][o, a] = nu[i:i + k] @ np.linalg.solve(S[i:i + k, i:i + k], nu[i:i + k])
                out["nun"][o, a] = nu[i] / np.sqrt(S[i, i])
                i += k


class DrivenNavigator:
    """Each run's filter object driven through the interface, epoch by epoch (see the
    module's docstring); ``drivers[r]`` the run's ``RunDriver``."""

    compiled = False
    own_model = False  # each filter is handed the truth's Phi and Qd (it may take its own)

    def __init__(self, batch, seq, run_filters, spec, tuning, phase, models, run_models):
        """run_filters: per run (its filter, its ``filter_contract.RunContract``)."""
        self.batch, self.seq, self.phase = batch, seq, phase
        self.models, self.run_models = models, run_models
        self.drivers = [RunDriver(batch, r, f, spec, tuning, c)
                        for r, (f, c) in enumerate(run_filters)]
        self.judged = errormodel.judged_states(seq.layout_f)

    def align(self, r):
        """Run r's fine alignment: per update j ``ins_step``, ``propagate``, every model
        asked, ``update`` with what they gave (nothing inside their outages), ``feed_back``,
        the records."""
        drv, ph, seq = self.drivers[r], self.phase, self.seq
        x = self.batch.x[r]
        out = np.empty((1, strapdown.N_OUT))
        raw_t, raw_v = self.batch.corrupt(  # the phase at once (one compiled call)
            r, ph.dtheta, self.batch.true_dv(r, ph.dv, ph.k0, ph.frames))
        nu_out = ph.rec.innovation[r]
        for j in range(len(seq.t)):
            mt, mv, _ = drv.ins_step(raw_t, raw_v, j * ph.block, ph.block, ph.block, out)
            drv.propagate(seq.t[j], seq.Phi[j], seq.Qd[j], mt, mv)
            ph.rec.x_minus[r, j] = drv.x
            got = [m.measure(seq.t[j], x, ph.truth[j], ph.rngs[r]) for m in self.models]
            nu_out[j] = np.nan
            given = [g for g in got if g is not None]
            if given:
                nu_out[j, given_columns(self.models, got)] = drv.update(given, seq.t[j])[0]
            drv.feed_back(seq.t[j])
            ph.q[r, j] = x[strapdown.Q]

    def filter_x(self, r):
        return self.drivers[r].x

    def filter_P(self, r):
        return self.drivers[r].checked_P(self.seq.t[-1])

    def start_navigation(self):
        """The alignment's filters carry on."""

    def navigate(self, r, chunk, labels):
        """Run r's chunk of aided navigation: per update ``ins_step``, ``propagate``, its
        models asked, ``update``, ``feed_back``, ``record`` at the output interval."""
        drv, models = self.drivers[r], self.run_models[r]
        x = self.batch.x[r]
        out = {f: a[r] for f, a in chunk.out.items()}
        raw_t, raw_v = self.batch.corrupt(  # the chunk at once
            r, chunk.dtheta, self.batch.true_dv(r, chunk.dv, chunk.k0, chunk.frames))
        o = 0
        for j, t in enumerate(chunk.t_up):
            mt, mv, n_rec = drv.ins_step(raw_t, raw_v, j * chunk.step, chunk.step,
                                         self.batch.out_every, out["nav"][o:])
            drv.propagate(t, chunk.Phi[chunk.index[j]], chunk.Qd[chunk.index[j]], mt, mv)
            got = [m.measure(t, x, None, None) for m in models]
            nu, S = drv.update([g for g in got if g is not None], t, with_S=bool(n_rec))
            drv.feed_back(t)
            if n_rec:
                drv.record(o, t, out, self.judged, models, got, nu, S)
                o += 1
