"""A scenario's whole study: covariance, Monte-Carlo, closed-form index, summary, recording.

Orchestration only: ``run.covariance_run`` (covariance through the same phases),
``montecarlo`` (the nonlinear batch), ``analysis.index`` (the closed forms, where they
apply: stationary, no manoeuvre, the section-4 error terms) and ``outputs.recording``
(which draws what this module hands it).  Table 4: ``studies.table4``.
"""

import json
import os
from pathlib import Path

import numpy as np

from insbench.errors import FinishingFailure
from insbench import units as u
from insbench.atomic import write_atomic
from insbench.analysis import index, metrics
from insbench.estimation import alignment
from insbench.runs import montecarlo, run, storage
from insbench.runs.progress import Series, step as timed_step
from insbench.scenario import Scenario
from insbench.studies import verdict
from insbench.timing import whole
from insbench.attitude import euler_to_dcm
from insbench.truth import trajectory as truth_cols, turntable
from insbench.truth.motions import after_alignment, table4_motions
from insbench.truth.trajectory import Trajectory


def covariance_trms(sc: Scenario, alignment="filter"):
    """(TRMS [m], CovarianceResult of the navigation phase, the alignment's FilterSequence).

    An aided scenario's navigation phase is the closed loop of its filter and aids
    (``closed_loop.aided_navigation``: the aids' H and R along the truth, their schedules)."""
    if sc.aiding is not None:
        return aided_covariance(sc)
    traj, table = sc.trajectory(), sc.table_schedule()
    res, seq = run.covariance_run(traj, sc.imu_spec(), sc.alignment_config(),
                                  sc.navigate_s, sc.analysis.covariance_step_s, alignment,
                                  vertical=sc.vertical(), tuning=sc.tuning(), table=table)
    if table is not None and sc.turntable.readout().ship:
        # the ship's attitude, reported through the encoders: their variance added to the
        # IMU's attitude errors' (independent of them; ``turntable.ship_attitude_variance``)
        rec = traj.at(res.t)
        C_bn = euler_to_dcm(rec[:, truth_cols.YAW], rec[:, truth_cols.PITCH], rec[:, truth_cols.ROLL])
        res.var_phi = res.var_phi + turntable.ship_attitude_variance(
            C_bn, table.angles(res.t)[0][:, 0], sc.turntable.readout().variance(table.axes))
    return res.trms, res, seq


def aided_covariance(sc: Scenario):
    """(TRMS [m], CovarianceResult, FilterSequence) of an aided scenario: the alignment's
    closed loop carried on through the aided navigation.  It is the linear error-state
    filter's with the scenario's tuning, whatever ``filter.type`` says: the prediction a
    nonlinear or user's filter is compared with."""
    from insbench.estimation import closed_loop, errormodel
    from insbench.runs.worker import aid_models
    traj, spec, config = sc.trajectory(), sc.imu_spec(), sc.alignment_config()
    layout = errormodel.StateLayout.from_spec(spec)
    seq = alignment.filter_sequence(traj, layout, spec,
                                    alignment.initial_covariance(layout, spec, traj, config),
                                    config, sc.vertical(), sc.tuning())
    models = aid_models(sc, traj, [0])(0, seq.layout_f)  # run 0's schedule; H, R along the truth
    res = closed_loop.aided_navigation(traj, layout, spec, seq, sc.timing(), sc.aiding.interval_s,
                                       models, sc.vertical(), sc.tuning())
    return res.trms, res, seq


def index_applies(sc: Scenario):
    """The closed-form index applies: stationary, no manoeuvre, no aids, no turntable (its
    sensor errors are fixed in the IMU, which then stays level and still), T >= 24 h (the
    indices average the Earth-period terms over whole periods)."""
    m = sc.motion
    return sc.aiding is None and sc.turntable is None and not (m.moves or m.heading_segments or m.sea_state.roll_deg or m.sea_state.pitch_deg
                or sc.navigation.duration_h < 24.0)


def index_trms(sc: Scenario):
    """eq (48) RSS eq (58) [m] where it applies (``index_applies``), else None."""
    if not index_applies(sc):
        return None
    return float(index.combined_trms(sc.imu_spec(), sc.site.lat_deg * u.DEG, sc.navigate_s))


def trms_curves(sc: Scenario, cres, mc=None):
    """What the recording's TRMS panel draws, on the covariance epochs ``cres.t``: name ->
    TRMS [m] over [end of alignment, t]: the covariance's, the Monte-Carlo ensemble's
    (interpolated onto the covariance epochs it shares) and the index where it applies."""
    t0 = sc.alignment_config().duration
    curves = {"covariance": cres.trms_curve}
    if mc is not None:
        curves["Monte-Carlo"] = np.interp(cres.t, mc.t + t0, np.sqrt(mc.trms_curve_ms))
    if index_applies(sc):
        curves["index eq48+eq58"] = index.combined_trms(sc.imu_spec(), sc.site.lat_deg * u.DEG,
                                                        np.maximum(cres.t - t0, 1.0))
    return curves


def _summary(sc, cov_m, idx_m, res=None, out=None, cres=None, judged=None):
    """The study's summary dict (``summary.json``, written into ``out`` where given) of its
    covariance TRMS ``cov_m`` and index ``idx_m`` [m], its summarised Monte-Carlo ``res``
    and navigation covariance ``cres``; its verdict (``studies.verdict``) with the check's
    judgement ``judged`` where it was judged (``verdict.verdict``'s ``check``)."""
    summary = {"scenario": sc.name, "sha256": sc.sha256(), "runs": 0,
               "trms_nmi": {"covariance": None if cov_m is None else cov_m / u.NMI,
                            "monte_carlo": None,
                            "monte_carlo_stderr": None,
                            "index": None if idx_m is None else idx_m / u.NMI},
               "outputs": {}}
    if res is not None:
        summary["runs"] = res.n
        summary["run_ids"] = storage.run_ranges(res.run_ids)
        summary["trms_nmi"]["monte_carlo"] = res.trms_m / u.NMI
        summary["trms_nmi"]["monte_carlo_stderr"] = res.trms_stderr_m / u.NMI
        summary["filter"] = verdict.filter_description(sc)
        if sc.aiding is not None:
            # per navigation error: its unit in the key (m, m/s, rad); the filter's own sigma
            # is stored for the horizontal position (worker.FILTER_SERIES)
            summary["errors_at_end"] = {
                q: {f"monte_carlo_rms_{unit}": float(res.envelope(q, "rms")[-1]),
                    f"filter_sigma_{unit}": (float(res.envelope(f"sigma_{q}", "rms")[-1])
                                             if q in ("north", "east") else None),
                    f"covariance_sigma_{unit}": None if cres is None else float(cres.sigma[q][-1])}
                for q, unit in (("north", "m"), ("east", "m"), ("v_N", "mps"), ("v_E", "mps"),
                                ("phi_N", "rad"), ("phi_E", "rad"), ("phi_D", "rad"))}
    summary["verdict"] = verdict.verdict(sc, summary, res, cres,
                                         None if res is None else aid_availability(sc, res.t), judged)
    if out is not None:
        files = ((("runs", "runs.parquet"), ("envelopes", "envelopes.parquet")) if res is not None else ())
        summary["outputs"] = {k: str(out / f) for k, f in files + (
            ("covariance", "covariance.parquet"), ("scenario", "scenario.yaml"), ("summary", "summary.json"))}
        _write_summary(out, summary)
    return summary


def _write_summary(out, summary):
    write_atomic(out / "summary.json",
                         lambda p: p.write_text(json.dumps(summary, indent=1) + "\n"))


class FinishingError(FinishingFailure, RuntimeError):
    """A step after the Monte-Carlo (the recording, the report) failed.  The results it draws
    from are complete on disk; the one-line message says what failed, where the traceback
    was written, and the command that rebuilds that output alone."""


def finishing(what, out, rebuild, call, kept="the results are complete"):
    """Run ``call()``, a step that only draws finished results.  Any failure becomes a
    :class:`FinishingError`; its traceback goes to ``out/<what>-error.txt``.  A refusal
    (``storage.OutputError``: nothing was written) stays what it is."""
    import traceback
    try:
        return call()
    except (KeyboardInterrupt, FinishingError, storage.OutputError):
        raise
    except Exception as e:
        log = Path(out) / f"{what}-error.txt"
        try:
            log.parent.mkdir(parents=True, exist_ok=True)
            log.write_text(traceback.format_exc())
            where = f"traceback in {log}"
        except OSError:
            where = "no traceback written"
        msg = (str(e).strip().splitlines() or [""])[0]
        raise FinishingError(f"writing the {what} failed ({type(e).__name__}: {msg}; {where}); "
                             f"{kept}; rebuild the {what} alone with "
                             f"`{rebuild}`") from None


def _record(sc, out, summary, res, cres, seq):
    """Write ``out/recording.rrd`` (from the MonteCarloResult ``res``) and name it in
    ``summary.json``."""
    from insbench.outputs import recording

    availability = None if res is None else aid_availability(sc, res.t)
    bands = None if availability is None else consistency_bands(sc, res.n)
    outside = None if bands is None else epochs_outside(res, bands)

    def write():
        with timed_step(f"writing {out / 'recording.rrd'}"):
            _write()

    def _write():
        path = recording.write(out / "recording.rrd", sc, summary, res, cres, seq,
                               trms_curves(sc, cres, res), availability=availability, bands=bands,
                               outside=outside, histograms=None if res is None else nis_densities(res),
                               table=table_angles(sc))
        summary["outputs"]["recording"] = str(path)
        if availability is not None:
            from insbench.outputs import figures
            figures.aided_figure(out / "aided.png", f"{sc.name} ({sc.filter_name}): horizontal "
                                 f"errors, aided navigation", cres, res, availability)
            figures.consistency_figure(out / "consistency.png", f"{sc.name} ({sc.filter_name}): "
                                       f"ANEES and ANIS over {res.n} runs", res, bands, availability)
            summary["outputs"]["figure"] = str(out / "aided.png")
            summary["outputs"]["consistency_figure"] = str(out / "consistency.png")
        _write_summary(out, summary)
    finishing("recording", out, f"insbench record {out}", write)


def aid_availability(sc: Scenario, t):
    """{aid: (n,) 1.0 where the aid measures, 0.0 inside its outages} at t [s from the end of
    the alignment] (the outage schedules of ``sc.aiding``), or None without aids."""
    if sc.aiding is None:
        return None
    t_nav = sc.alignment.duration_h * u.HOUR
    return {name: (~sec.to_spec(t_nav).outages.inside(np.asarray(t) + t_nav)).astype(float)
            for name, sec in sc.aiding.present().items()}


def consistency_bands(sc: Scenario, runs):
    """{series: (low, high, dof)}: the per-epoch 99 % bands of the ANEES of the judged
    navigation errors and of each of their sub-states (``worker.nees_sub_states``) and each
    aid's ANIS over ``runs`` runs (``consistency.epoch_band``)."""
    from insbench.analysis import consistency
    from insbench.runs.worker import aid_rows, nees_sub_states
    out = {f"nees_{name}": consistency.epoch_band(len(i), runs) + (len(i),) for name, i in nees_sub_states()}
    for name in sc.aiding.present():
        out[f"nis_{name}"] = consistency.epoch_band(aid_rows(name), runs) + (aid_rows(name),)
    return out


def nis_densities(mc):
    """{``nis_<aid>``: (centres, observed, expected, width, count, beyond, dof)}: each aid's NIS
    histogram over runs and records (``MonteCarloResult.histograms``) as a density (count per
    bin over all values counted and the bin width), beside chi2(dof)'s mean density over each
    bin ((F(b) - F(a)) / width, F its CDF): an honest filter's two agree within the counts'
    Poisson scatter.  ``beyond``: the share of values past the last bin."""
    from scipy.stats import chi2
    out = {}
    for name, (edges, counts, beyond, dof) in (mc.histograms or {}).items():
        total = int(counts.sum()) + beyond
        if not total:
            continue
        width = float(edges[1] - edges[0])
        out[name] = (0.5 * (edges[1:] + edges[:-1]), counts / (total * width),
                     np.diff(chi2.cdf(edges, dof)) / width, width, total, beyond / total, dof)
    return out


#: samples per period of the turntable's schedule in its panel, and the periods shown
TABLE_SAMPLES, TABLE_PERIODS = 200, 3


def table_angles(sc: Scenario):
    """The turntable's angles for its panel, or None without one: (t [s after the
    alignment], A [deg], B [deg] or None for a one-axis table, (start, end) [s]) over the
    spin-up and the first ``TABLE_PERIODS`` periods from the start of the turning (the end
    of the coarse alignment), ``TABLE_SAMPLES`` a period; angles wrapped to [-45, 315) deg, so
    that the indexing positions read 0, 90, 180, 270."""
    table = sc.table_schedule()
    if table is None:
        return None
    t0 = sc.alignment.duration_h * u.HOUR
    end = min(table.start + table.lead_s + TABLE_PERIODS * table.period, t0 + sc.navigate_s)
    t = np.arange(table.start, end, table.period / TABLE_SAMPLES)
    A = (np.degrees(table.angles(t)[0]) + 45.0) % 360.0 - 45.0
    return (t - t0, A[:, 0], None if table.axes == 1 else A[:, 1], (table.start - t0, end - t0))


def epochs_outside(mc, bands):
    """{series: the fraction of its epochs at which the mean over runs (``mc``'s envelope)
    lies outside its per-epoch band (``consistency_bands``)}, over the epochs where it is
    defined (an ANIS has none in an outage).  A per-epoch reading for the eye: epochs share
    their runs, so it is no test (the verdict is ``studies.check``'s); a consistent filter
    has about 1 % outside, in runs of neighbouring epochs."""
    out = {}
    for name, (lo, hi, _) in bands.items():
        x = mc.envelope(name, "mean")
        x = x[np.isfinite(x)]
        out[name] = float(np.mean((x < lo) | (x > hi))) if len(x) else 0.0
    return out


def results_dir(sc: Scenario, path, given=None):
    """(the results folder of scenario ``sc`` read from ``path``, where that came from): the
    folder ``given`` (``--out``), else the scenario's outputs.dir, else results/<name>."""
    if given:
        return given, "--out"
    if sc.outputs.dir:
        return sc.outputs.dir, f"{path}: outputs.dir"
    return f"results/{sc.name}", f"{path}: name"


def cluster_for(sc: Scenario, cluster="processes"):
    """The executor a study of ``sc`` runs on: ``cluster`` as given, except that the default
    ("processes") gives way to the scenario's own ``analysis.scheduler``."""
    if cluster == "processes" and sc.analysis.scheduler:
        return sc.analysis.scheduler
    return cluster


def run_scenarios(scenarios, outs, mc=True, workers=None, cluster="processes", progress=True,
                  force=False, recording=True, judge=None):
    """Covariance, Monte-Carlo (all scenarios' batches on one executor) and index; summaries.
    ``judge(sc, out)``: a study's consistency judgement from its finished runs
    (``consistency.verdict``'s dict; ``studies.check``), into its verdict and recording.

    A recording that cannot be written does not stop the other scenarios; their failures are
    raised together at the end as one :class:`FinishingError`."""
    outs = [Path(o) for o in outs]
    if len(scenarios) == 1:  # the scenario's own analysis settings, unless overridden
        workers = workers or scenarios[0].analysis.workers
        cluster = cluster_for(scenarios[0], cluster)
    workers = workers or os.cpu_count() or 1
    if mc and cluster not in ("processes", "local"):  # before anything is written
        montecarlo.check_scheduler(cluster)
    with montecarlo.held() as jobs:
        for sc, o in zip(scenarios, outs):  # every folder owned and its scenario recorded
            jobs.append(montecarlo.prepare_job(sc if mc else sc.with_analysis(runs=0), o,
                                               sc.analysis.workers or workers, force=force))
        live = [j for j in jobs if j.todo]
        if live:
            montecarlo.execute(live, workers, cluster, progress)
        summaries, failed = [], []
        series = Series(len(scenarios))
        for sc, out, job in zip(scenarios, outs, jobs):
            with (series.step if len(scenarios) > 1 else timed_step)(f"covariance analysis of {sc.name}"):
                cov_m, cres, seq = covariance_trms(sc)
            write_covariance(out, sc, cres)
            res = None
            if job.sc.analysis.runs > 0:
                with timed_step(f"summarising the {job.sc.analysis.runs} runs of {sc.name}"):
                    res = montecarlo.finish_job(job)
            judged = None if judge is None or res is None else judge(sc, out)
            s = _summary(sc, cov_m, index_trms(sc), res, out, cres, judged)
            if recording and sc.outputs.recording and res is not None:
                try:
                    _record(sc, out, s, res, cres, seq)
                except FinishingError as e:
                    failed.append(str(e))
            summaries.append(s)
    if failed:
        raise FinishingError(failed[0] if len(failed) == 1 else
                             f"{len(failed)} recordings failed; first: {failed[0]}")
    return summaries


def run_scenario(sc: Scenario, out, mc=True, workers=None, cluster="processes", progress=True,
                 force=False, recording=True, judge=None):
    """Covariance, Monte-Carlo (unless ``mc`` is false or runs = 0), index and the recording;
    a summary dict (``judge``: as ``run_scenarios``')."""
    return run_scenarios([sc], [out], mc, workers, cluster, progress, force, recording, judge)[0]


def record(out):
    """Rebuild ``out/recording.rrd`` from the finished results in ``out`` (no simulation):
    the scenario stored there, its batch files, and the covariance (recomputed: it is
    deterministic); a check's verdict (``insbench check``) kept from its ``summary.json``.
    Returns the summary dict."""
    out = Path(out)
    if not (out / "scenario.yaml").is_file():  # (the lock would create the folder)
        raise storage.OutputError(f"{out}: no results here (no scenario.yaml)")
    with storage.FolderLock(out):
        sc, res = montecarlo.load_result(out)
        cov_m, cres, seq = covariance_trms(sc)
        write_covariance(out, sc, cres)
        try:  # (before the summary is written again)
            judged = json.loads((out / "summary.json").read_text())["verdict"]["check"]
        except (OSError, ValueError, KeyError, TypeError):
            judged = None
        s = record_result(sc, out, res, cres, seq, judged)  # the check's, as it judged
    return s


def record_result(sc: Scenario, out, res, cres, seq, judged=None):
    """The summary (``summary.json``) and recording (``out/recording.rrd``) of finished runs:
    ``res`` (``MonteCarloResult``), the navigation covariance ``cres`` and the alignment's
    ``seq`` (``alignment.FilterSequence`` or ``covariance_cache.AlignmentSigmas``; None: no
    alignment panels), ``judged`` the check's judgement where there is one.  Returns the
    summary dict."""
    s = _summary(sc, cres.trms, index_trms(sc), res, out, cres, judged)
    _record(sc, out, s, res, cres, seq)
    return s


def covariance_summary(cres):
    """The end of a navigation covariance (``CovarianceResult``) as ``insbench covariance``
    prints it: TRMS, 1 sigma north and east, CEP50 and the 95 % radial bound at the end."""
    return {"hours": float(cres.t[-1] - cres.t[0]) / u.HOUR,
            "trms_m": cres.trms, "trms_nmi": cres.trms / u.NMI,
            "sigma_north_end_m": float(cres.sigma["north"][-1]),
            "sigma_east_end_m": float(cres.sigma["east"][-1]),
            "cep50_end_m": float(metrics.cep50(cres.P_ne[-1])),
            "radial_95_end_m": float(metrics.radial_bound(cres.P_ne[-1], 0.95)), "states": cres.layout.n}


def scenario_covariance(sc: Scenario):
    """``insbench covariance SCENARIO``: the scenario's own covariance (its motion, errors,
    alignment filter, aids), a summary dict (``covariance_summary``, the index where it
    applies), and the CovarianceResult."""
    _, cres, _ = covariance_trms(sc)
    out = {"scenario": sc.name, "sha256": sc.sha256(), "alignment": "filter", **covariance_summary(cres)}
    idx = index_trms(sc)
    if idx is not None:
        out["index_nmi"], out["index"] = idx / u.NMI, "eq48+eq58"
    return out, cres


def covariance_table(sc: Scenario, cres):
    """The covariance history as a table at the recording's epochs (``outputs.decimation_s``,
    ``recording.logged_epochs``), the unit in every column name: ``t_h`` (from the end of the
    alignment, as ``envelopes.parquet``), the 1 sigma of each navigation error, the RMS
    radial, the 95 % radial bound and the TRMS over [0, t]."""
    import pandas as pd
    from insbench.outputs.recording import logged_epochs
    keep = logged_epochs(cres.t, sc.outputs.decimation_s)
    s = cres.sigma
    cols = {"t_h": (cres.t[keep] - cres.t[0]) / u.HOUR}
    for q, unit in (("north", "m"), ("east", "m"), ("down", "m"), ("v_N", "mps"), ("v_E", "mps"),
                    ("v_D", "mps"), ("phi_N", "rad"), ("phi_E", "rad"), ("phi_D", "rad")):
        cols[f"sigma_{q}_{unit}"] = s[q][keep]
    cols["rms_radial_m"] = s["radial"][keep]
    cols["radial_95_m"] = metrics.radial_bound_history(cres.P_ne[keep], 0.95)
    cols["trms_m"] = cres.trms_curve[keep]
    return pd.DataFrame(cols)


def write_covariance(out, sc, cres):
    """``out/covariance.parquet``: the covariance history (``covariance_table``)."""
    table = covariance_table(sc, cres)
    write_atomic(Path(out) / "covariance.parquet", lambda p: table.to_parquet(p, index=False))


def motion_covariance(motion, lat, spec, navigate, step, align="none", align_s=3600.0):
    """The covariance of a named Table 4 motion (``truth.motions``) after an alignment of
    ``align_s`` [s] (coarse: 300 s or half of it), a summary dict for ``insbench covariance``.

    lat [rad]; spec: ``ImuSpec``; navigate, step [s]; align: as ``run.covariance_run``.
    Where the closed forms apply (stationary, alignment errors "none" or "independent")
    the dict also holds the index eq (51) or eq (48), RSS eq (58).  ValueError (one line)
    if ``step`` does not divide the durations.
    """
    for label, x in (("--hours", navigate), ("--align-hours", align_s)):
        whole(x, step, label, f"covariance steps (--step-s {step:g} s)")
    config = alignment.AlignmentConfig(duration=align_s, coarse=min(300.0, align_s / 2))
    traj = Trajectory(after_alignment(table4_motions(lat)[motion], align_s))
    with timed_step(f"covariance analysis, {motion}"):  # after the checks: their error is one line
        res, _ = run.covariance_run(traj, spec, config, navigate, step, align)
    out = {"motion": motion, "alignment": align, **covariance_summary(res)}
    if motion == "stationary" and align != "filter":
        method = "51+58" if align == "none" else "48+58"
        out["index_nmi"] = float(index.combined_trms(spec, lat, navigate, method) / u.NMI)
        out["index"] = "eq51+eq58" if align == "none" else "eq48+eq58"
    return out
