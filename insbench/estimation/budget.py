"""Error budget: the navigation errors' covariance split over its independent sources.

The true errors' covariance is linear in the sources' variances.  Each source s (a sensor
error term on one axis or slot, a white noise on one axis, an initial error the alignment
settings give, the alignment reference's noise) enters the analysis as

* P0_s, its share of the covariance where the analysis starts (the start of the fine
  alignment: the coarse alignment's coupling of the biases into the attitude included;
  or the start of navigation for ``align`` "independent" and "none"),
* Q_s, its share of the continuous process noise (white noises, Gauss-Markov drives),
* R_s, its share of the alignment's measurement noise,

while everything else is common to all of them: the transition matrices along the truth,
the filter's gains (from its own covariance, computed once from the whole spec), and the
closed-loop maps of its updates and feedback (``closed_loop.joint_update``).  So

    P(t) = sum over s of P_s(t),   P_s(t_k+1) = A P_s A^T + Q_d,s,   P_s+ = M P_s M^T + N R_s N^T

exactly: the alignment's coupling carries each source into the attitude errors under its
own name (the alignment error is not a source of its own).  Q_d,s is Q_s's exact
(Van Loan) discretisation on the common F.  A source with no Q_s and no R_s (a bias, a
scale factor, a misalignment, an initial error) is carried as the columns L_s of its
P0_s = L_s L_s^T (``_columns``): all of them together as one n x C matrix, X <- A X,
X <- M X, so the many constant sources cost one propagation of C columns, not C
covariance runs.  The TRMS^2 over [0, T] is linear in the horizontal variance, so the
sources' TRMS^2 add up to the total's too.

Names: a source is named by the scenario's error key and the axis (``gyro_bias_dph x``,
``accel_misalignment_arcsec xy``, ``arw_dpsh z``), or by what the alignment settings give
(``alignment reference noise``, ``alignment heading offset``, ``coarse alignment tilt``,
``coarse alignment heading``), the gravity field's by its component (``gravity dov north``,
``gravity dov east``, ``gravity anomaly``, ``gravity field`` for its deterministic residual).
"""

from dataclasses import dataclass, replace

import numpy as np

from insbench.analysis import metrics
from insbench.estimation import alignment, closed_loop, covariance, errormodel, filters, measurements
from insbench.ins import strapdown
from insbench.sensors.imu_errors import ImuSpec, SensorSpec
from insbench.truth import gravity

#: the scenario's error key of each sensor block's term, and of each triad's white noise
BLOCK_KEYS = {"b_g": "gyro_bias_dph", "gm_g": "gyro_gm_dph", "sf_g": "gyro_sf_ppm",
              "ma_g": "gyro_misalignment_arcsec", "b_a": "accel_bias_ug", "gm_a": "accel_gm_ug",
              "sf_a": "accel_sf_ppm", "ma_a": "accel_misalignment_arcsec"}
NOISE_KEYS = {"gyro": "arw_dpsh", "accel": "vrw_ug_rthz"}
#: the sources the alignment settings give (not the IMU): their names
REFERENCE_NOISE = "alignment reference noise"
ALIGNMENT = "alignment"  #: the tag of the alignment reference's measurement noise
HEADING_OFFSET = "alignment heading offset"
COARSE_TILT, COARSE_HEADING = "coarse alignment tilt", "coarse alignment heading"
#: the key of the gravity field's sources (their names start with it)
GRAVITY_KEY = "gravity"
_SIGMA_FIELDS = ("bias", "noise", "gm_sigma", "scale_factor", "misalignment")


@dataclass(frozen=True)
class Source:
    """One independent source: its name and the scenario key it belongs to (``key``: an
    error key of ``schema.ErrorTerms``, or the name of an alignment or aiding source); the
    truth's IMU spec with this source alone (``spec``); the alignment settings' share
    (``config``, whose initial-error sigmas are this source's alone); the measurement noise
    it carries (``noise_of``: ``ALIGNMENT`` for the alignment reference's, an aid's name, or
    None)."""
    name: str
    key: str
    spec: ImuSpec
    config: alignment.AlignmentConfig
    noise_of: str = None


def _zero(triad: SensorSpec):
    return replace(triad, **{f: 0.0 for f in _SIGMA_FIELDS}, quantum=0.0)


def _alone(spec: ImuSpec, triad, attr, slot):
    """``spec`` with every sigma zero but ``triad``'s ``attr`` on ``slot`` (time constants kept)."""
    values = np.zeros_like(getattr(getattr(spec, triad), attr))
    values[slot] = getattr(getattr(spec, triad), attr)[slot]
    parts = {"gyro": _zero(spec.gyro), "accel": _zero(spec.accel)}
    parts[triad] = replace(parts[triad], **{attr: values})
    return ImuSpec(**parts)


def sources(layout: errormodel.StateLayout, spec: ImuSpec, config: alignment.AlignmentConfig,
            align="filter", aids=()):
    """The independent sources of a covariance analysis (module docstring), in state order:
    the sensor blocks' slots, the white noises per axis, the alignment settings', then each
    aid's measurement noise (``aids``: their names)."""
    quiet = replace(config, heading_offset=0.0, moving_tilt_sigma=0.0, moving_heading_sigma=0.0)
    none = ImuSpec(gyro=_zero(spec.gyro), accel=_zero(spec.accel))
    names = layout.names
    out = []
    for block, size, attr, triad in errormodel.SENSOR_BLOCKS:
        if block not in layout:
            continue
        for j in range(size):
            if getattr(getattr(spec, triad), attr)[j] == 0.0:
                continue
            axis = names[layout[block].start + j].rsplit("_", 1)[1]
            out.append(Source(f"{BLOCK_KEYS[block]} {axis}", BLOCK_KEYS[block],
                              _alone(spec, triad, attr, j), quiet))
    for triad in ("gyro", "accel"):
        for j, axis in enumerate("xyz"):
            if getattr(spec, triad).noise[j] != 0.0:
                out.append(Source(f"{NOISE_KEYS[triad]} {axis}", NOISE_KEYS[triad],
                                  _alone(spec, triad, "noise", j), quiet))
    out += _gravity_sources(layout, spec, quiet)
    out += [Source(f"{aid} noise", f"{aid} noise", none, quiet, noise_of=aid) for aid in aids]
    if align != "filter":
        return out
    out.append(Source(REFERENCE_NOISE, REFERENCE_NOISE, none, quiet, noise_of=ALIGNMENT))
    if config.heading_offset:
        out.append(Source(HEADING_OFFSET, HEADING_OFFSET, none, replace(quiet, heading_offset=config.heading_offset)))
    if config.method == "inertial":
        out.append(Source(COARSE_TILT, COARSE_TILT, none, replace(quiet, moving_tilt_sigma=config.moving_tilt_sigma)))
        out.append(Source(COARSE_HEADING, COARSE_HEADING, none,
                          replace(quiet, moving_heading_sigma=config.moving_heading_sigma)))
    return out


def _gravity_sources(layout, spec: ImuSpec, quiet):
    """The gravity field's sources (``truth.gravity``): each random component of the field
    (``gravity dov north``, ``gravity dov east``, ``gravity anomaly``) and its
    deterministic residual (``gravity field``: a constant, a grid, a compensation grid,
    one source: its components' errors add coherently)."""
    none = ImuSpec(gyro=_zero(spec.gyro), accel=_zero(spec.accel))
    out = []
    for c, block in enumerate(errormodel.GRAVITY_BLOCKS):
        if block in layout:
            out.append(Source(f"{GRAVITY_KEY} {gravity.COMPONENTS[c]}", GRAVITY_KEY,
                              replace(none, gravity=spec.gravity.with_only(component=c)), quiet))
    if errormodel.GRAVITY_FIELD in layout:
        out.append(Source(f"{GRAVITY_KEY} field", GRAVITY_KEY,
                          replace(none, gravity=spec.gravity.with_only(deterministic=True)), quiet))
    return out


def initial_share(layout, source: Source, trajectory, align="filter"):
    """P0_s (n, n): the source's share of the covariance where the analysis starts (the
    functions of the whole analysis, on the source's spec and alignment settings alone)."""
    if align == "filter":
        return alignment.initial_covariance(layout, source.spec, trajectory, source.config)
    if align == "independent":
        return covariance.initial_covariance(layout, source.spec, covariance.independent_alignment_sigma(
            source.spec, trajectory.lat0, trajectory.C_bn0))
    if align == "none":
        return covariance.initial_covariance(layout, source.spec)
    raise ValueError(f"unknown alignment option {align!r}")


def _columns(P, rtol=1e-13):
    """L (n, r) with L L^T = P for a PSD P of low rank (eigenvalues below rtol of the
    largest dropped: they are rounding)."""
    lam, vec = np.linalg.eigh(0.5 * (P + P.T))
    keep = lam > rtol * max(lam[-1], 0.0)
    return vec[:, keep] * np.sqrt(lam[keep])


@dataclass
class Budget:
    """Each source's share of the navigation phase's covariance.

    names, keys: (S,) the sources (``Source``); t (N+1,) [s] the covariance epochs (from
    t = 0); P_ne (S, N+1, 2, 2) [m^2] each source's covariance of the north and east
    errors; P_end (S, n, n) its full covariance at the end (the layout's states).
    """
    names: list
    keys: list
    t: np.ndarray
    P_ne: np.ndarray
    P_end: np.ndarray
    layout: errormodel.StateLayout

    @property
    def horizontal_ms(self):
        """(S, N+1) [m^2]: each source's E[dN^2 + dE^2]."""
        return self.P_ne[:, :, 0, 0] + self.P_ne[:, :, 1, 1]

    @property
    def trms2(self):
        """(S,) [m^2]: each source's share of TRMS^2 over the navigation phase (they add up
        to the total's TRMS^2: the TRMS^2 is a time average of the horizontal variance)."""
        return self.trms2_at(len(self.t) - 1)

    def trms2_at(self, k):
        """(S,) [m^2]: the shares of TRMS^2 over [t[0], t[k]]."""
        return np.square(metrics.covariance_trms_curve(
            self.P_ne[:, :k + 1, 0, 0], self.P_ne[:, :k + 1, 1, 1])[:, -1])


def _driven(source: Source):
    """The source has process or measurement noise (it is carried as a covariance)."""
    s = source.spec
    return source.noise_of is not None or s.gravity.has_random or any(
        np.any(getattr(s, t).noise) or np.any(getattr(s, t).gm_sigma) for t in ("gyro", "accel"))


class _Shares:
    """The sources' shares of the closed loop's joint state z = [INS errors y (n); filter
    x_hat (n_f)]: the constant sources' columns X (nz, C) and the driven sources'
    covariances D (S, nz, nz), each carried through the loop's transition and update maps
    (``closed_loop.ClosedLoop``: A, M, N) with its own share of the process and measurement
    noise."""

    def __init__(self, X, D, noise_of, n):
        self.X, self.D, self.noise_of, self.n = X, D, list(noise_of), n

    def step(self, A, Qd, M, N, noise):
        """One interval and its update: Qd (S, n, n) the shares' Q_d; noise {tag: (columns
        of N, R block)} of the measurements made."""
        n = self.n
        self.X = M @ (A @ self.X)
        D = A @ self.D @ A.T
        D[:, :n, :n] += Qd
        D = M @ D @ M.T
        for s, tag in enumerate(self.noise_of):
            if tag in noise:
                cols, R = noise[tag]
                D[s] += N[:, cols] @ R @ N[:, cols].T
        self.D = 0.5 * (D + np.swapaxes(D, -1, -2))


def _alignment(trajectory, layout, spec, config, vertical, tuning, shares, carried, P0, table=None):
    """Step ``carried`` (``_Shares``) through the fine alignment's closed loop, beside its
    filter (``alignment.filter_sequence`` from the whole P0; the truth's Q_d the shares'
    sum); returns the filter's sequence."""
    layout_f, _ = alignment.filter_layout(layout, config)
    _, R = measurements.stacked(alignment.measurement_models(layout_f, config, trajectory.lat0,
                                                             trajectory.h0))
    noise = {ALIGNMENT: (slice(0, len(R)), R)}
    return alignment.filter_sequence(trajectory, layout, spec, P0, config, vertical, tuning,
                                     shares=shares,
                                     on_step=lambda A, Qd, M, N: carried.step(A, Qd, M, N, noise),
                                     table=table)


def _start(layout, src, trajectory, align, n_f):
    """(driven indices, constant indices, column owners, ``_Shares`` at the start, the whole P0)."""
    P0 = [initial_share(layout, s, trajectory, align) for s in src]
    driven = [i for i, s in enumerate(src) if _driven(s)]
    const = [i for i, s in enumerate(src) if not _driven(s)]
    cols = [_columns(P0[i]) for i in const]
    owner = np.concatenate([np.full(c.shape[1], i) for i, c in zip(const, cols)] + [np.zeros(0, int)])
    n = layout.n
    X = np.zeros((n + n_f, len(owner)))
    X[:n] = np.hstack(cols + [np.zeros((n, 0))])
    D = np.zeros((len(driven), n + n_f, n + n_f))
    D[:, :n, :n] = np.array([P0[i] for i in driven]).reshape(-1, n, n)
    return driven, const, owner, _Shares(X, D, [src[i].noise_of for i in driven], n), sum(P0)


def _result(src, driven, const, owner, t, P_pos, X_pos, T, D_end, X_end, layout):
    """The Budget from the records: P_pos (S_d, m, 3, 3) of the driven sources, X_pos
    (m, 3, C) the columns' position rows, in rad/rad/m; T (m, 2, 3) to north/east metres."""
    P_ne = np.empty((len(src), len(t), 2, 2))
    P_end = np.empty((len(src), layout.n, layout.n))
    for s, i in enumerate(driven):
        P_ne[i] = T @ P_pos[s] @ np.swapaxes(T, -1, -2)
        P_end[i] = D_end[s]
    X_ne = T @ X_pos
    for i in const:
        c = owner == i
        P_ne[i] = X_ne[:, :, c] @ np.swapaxes(X_ne[:, :, c], -1, -2)
        P_end[i] = X_end[:, c] @ X_end[:, c].T
    return Budget(names=[s.name for s in src], keys=[s.key for s in src], t=t, P_ne=P_ne,
                  P_end=P_end, layout=layout)


def analyse(trajectory, spec: ImuSpec, config: alignment.AlignmentConfig, navigate, step=10.0,
            align="filter", vertical=strapdown.HOLD, tuning=filters.Tuning(), table=None):
    """The budget of ``run.covariance_run`` with the same arguments (``table``: the IMU's
    turntable): each source's share of the navigation phase's covariance (module
    docstring); the shares add up to that run's.

    Returns
    -------
    Budget
    """
    layout = errormodel.StateLayout.from_spec(spec)
    src = sources(layout, spec, config, align)
    n_f = len(alignment.filter_layout(layout, config)[1]) if align == "filter" else 0
    driven, const, owner, carried, P0 = _start(layout, src, trajectory, align, n_f)
    shares = [src[i].spec for i in driven]
    if align == "filter":
        _alignment(trajectory, layout, spec, config, vertical, tuning, shares, carried, P0, table)
    n = layout.n
    X, D = carried.X[:n], np.ascontiguousarray(carried.D[:, :n, :n])
    n_steps = covariance.step_count(navigate, step)
    pos = slice(errormodel.DLAT, errormodel.DLAT + 3)
    rec = np.empty((len(driven), n_steps + 1, covariance.N_REC))
    rec[:, 0] = [covariance.record_row(P) for P in D]
    X_pos = np.empty((n_steps + 1, 3, X.shape[1]))
    X_pos[0] = X[pos]
    lat, h = np.empty(n_steps + 1), np.empty(n_steps + 1)
    lat[0], h[0] = trajectory.lat0, trajectory.h0  # as covariance.analyse
    none_k, none_out, none_scale = np.zeros(0, np.int64), np.empty((0, n, n)), np.empty((0, n))
    scale = np.zeros(n)  # the round-off scale, unused: the shares' definiteness is not checked
    for k, kin, Phi, Qd, index in covariance.steps(trajectory, layout, spec, n_steps, step,
                                                   config.duration, vertical, shares=shares,
                                                   table=table):
        m = len(kin)
        for s in range(len(driven)):
            covariance.propagate_recorded(D[s], Phi, np.ascontiguousarray(Qd[s]), index,
                                  rec[s, k + 1:k + 1 + m], none_k, none_out, 0, scale, none_scale)
        for j in range(m):
            X = Phi[index[j]] @ X
            X_pos[k + 1 + j] = X[pos]
        lat[k + 1:k + 1 + m], h[k + 1:k + 1 + m] = kin.lat, kin.h
    T = errormodel.position_to_metres(lat, h)[:, :2, :]
    return _result(src, driven, const, owner, config.duration + step * np.arange(n_steps + 1),
                   rec[:, :, covariance.R_POS].reshape(len(driven), -1, 3, 3), X_pos, T, D, X, layout)


def analyse_aided(trajectory, spec: ImuSpec, config: alignment.AlignmentConfig, timing, interval,
                  models, aids, vertical=strapdown.HOLD, tuning=filters.Tuning()):
    """The budget of ``closed_loop.aided_navigation`` after the alignment filter (the
    arguments as there and ``study.aided_covariance``'s; ``aids`` the models' names): each
    source's share, each aid's measurement noise a source of its own."""
    from insbench.truth import trajectory as truth_cols
    layout = errormodel.StateLayout.from_spec(spec)
    src = sources(layout, spec, config, "filter", aids)
    n_f = len(alignment.filter_layout(layout, config)[1])
    driven, const, owner, carried, P0 = _start(layout, src, trajectory, "filter", n_f)
    shares = [src[i].spec for i in driven]
    seq = _alignment(trajectory, layout, spec, config, vertical, tuning, shares, carried, P0)
    n, pos = layout.n, slice(errormodel.DLAT, errormodel.DLAT + 3)
    records = {"P": [carried.D[:, pos, pos].copy()], "X": [carried.X[pos].copy()]}

    def step(A, Qd, M, N, given, recorded):
        noise, at = {}, 0
        for i in given:
            R = models[i].R_true
            noise[aids[i]] = (slice(at, at + len(R)), R)
            at += len(R)
        carried.step(A, Qd, M, N, noise)
        if recorded:
            records["P"].append(carried.D[:, pos, pos].copy())
            records["X"].append(carried.X[pos].copy())
    closed_loop.aided_navigation(trajectory, layout, spec, seq, timing, interval, models, vertical,
                                 tuning, shares=shares, on_step=step)
    t = timing.align_s + timing.output_s * np.arange(len(records["X"]))
    at = trajectory.at(t)
    T = errormodel.position_to_metres(at[:, truth_cols.LAT], at[:, truth_cols.H])[:, :2, :]
    return _result(src, driven, const, owner, t, np.stack(records["P"], axis=1),
                   np.array(records["X"]), T, carried.D[:, :n, :n], carried.X[:n], layout)
