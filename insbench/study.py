"""A scenario's whole study: covariance, Monte-Carlo and closed-form index; Table 4.

Orchestration only: ``run.covariance_run`` (covariance through the same phases),
``montecarlo.simulate`` (the nonlinear batch) and ``index`` (the closed forms, where
they apply: stationary, no manoeuvre, the section-4 error terms).
"""

import glob
import json
import os
from pathlib import Path

import numpy as np
import pandas as pd

from . import index as ix, metrics, montecarlo, run, storage, units as u
from .scenario import Scenario, load

#: the paper's Table 4 (nmi, 24 h TRMS): row -> (section-4 errors, all errors)
PAPER_TABLE4 = {1: (0.95, 0.98), 2: (1.04, 1.10), 3: (0.83, 0.87), 4: (0.89, 0.92),
                5: (0.92, 0.94), 6: (0.97, 1.01), 7: (1.09, 1.14)}
SCENARIO_DIR = Path(__file__).resolve().parent.parent / "scenarios"


def covariance_trms(sc: Scenario, alignment="filter"):
    """(TRMS [m], CovarianceResult of the navigation phase, the alignment's FilterSequence)."""
    res, seq = run.covariance_run(sc.trajectory(), sc.imu_spec(), sc.alignment_config(),
                                  sc.navigate_s, sc.analysis.covariance_step_s, alignment)
    return float(metrics.covariance_trms_curve(res.P_ne[:, 0, 0], res.P_ne[:, 1, 1])[-1]), res, seq


def index_trms(sc: Scenario):
    """eq (48) RSS eq (58) [m] where it applies (stationary, no manoeuvre, T >= 24 h: the
    indices average the Earth-period terms over whole periods), else None."""
    m = sc.motion
    if (m.speed_kn or m.heading_segments or m.sea_state.roll_deg or m.sea_state.pitch_deg
            or sc.navigation.duration_h < 24.0):
        return None
    t = sc.errors.terms()
    lat, T = sc.site.lat_deg * u.DEG, sc.navigate_s
    return float(ix.rss(ix.eq48(t.gyro_bias_dph * u.DPH, t.accel_bias_ug * u.UG, lat, T),
                        ix.eq58(t.arw_dpsh * u.DPSH, lat, T)))


def _summary(sc, cov_m, idx_m, res=None, out=None):
    summary = {"scenario": sc.name, "sha256": sc.sha256(), "runs": 0,
               "trms_nmi": {"covariance": cov_m / u.NMI, "monte_carlo": None,
                            "monte_carlo_stderr": None,
                            "index": None if idx_m is None else idx_m / u.NMI},
               "outputs": {}}
    if res is not None:
        summary["runs"] = res.n
        summary["run_ids"] = storage.run_ranges(res.run_ids)
        summary["trms_nmi"]["monte_carlo"] = res.trms_m / u.NMI
        summary["trms_nmi"]["monte_carlo_stderr"] = res.trms_stderr_m / u.NMI
        summary["outputs"] = {k: str(out / f) for k, f in (
            ("runs", "runs.parquet"), ("envelopes", "envelopes.parquet"),
            ("scenario", "scenario.yaml"), ("summary", "summary.json"))}
        _write_summary(out, summary)
    return summary


def _write_summary(out, summary):
    storage.write_atomic(out / "summary.json",
                         lambda p: p.write_text(json.dumps(summary, indent=1) + "\n"))


class FinishingError(RuntimeError):
    """A step after the Monte-Carlo (the recording, the report) failed.  The results it draws
    from are complete on disk; the one-line message says what failed, where the traceback
    was written, and the command that rebuilds that output alone."""


def _finishing(what, out, rebuild, call, kept="the results are complete"):
    """Run ``call()``, a step that only draws finished results.  Any failure becomes a
    :class:`FinishingError`; its traceback goes to ``out/<what>-error.txt``."""
    import traceback
    try:
        return call()
    except (KeyboardInterrupt, FinishingError):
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
    from . import recording as rec_mod

    def write():
        path = rec_mod.write(out / "recording.rrd", sc, summary, res, cres, seq)
        summary["outputs"]["recording"] = str(path)
        _write_summary(out, summary)
    _finishing("recording", out, f"insbench record {out}", write)


def cluster_for(sc: Scenario, cluster="processes"):
    """The executor a study of ``sc`` runs on: ``cluster`` as given, except that the default
    ("processes") gives way to the scenario's own ``analysis.scheduler``."""
    if cluster == "processes" and sc.analysis.scheduler:
        return sc.analysis.scheduler
    return cluster


def run_scenarios(scenarios, outs, mc=True, workers=None, cluster="processes", progress=True,
                  force=False, recording=True):
    """Covariance, Monte-Carlo (all scenarios' batches on one executor) and index; summaries.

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
        for sc, o in zip(scenarios, outs):
            jobs.append(montecarlo.prepare_job(sc, o, sc.analysis.workers or workers, force=force)
                        if mc and sc.analysis.runs > 0 else None)
        live = [j for j in jobs if j is not None]
        if live:
            montecarlo.execute(live, workers, cluster, progress)
        summaries, failed = [], []
        for sc, out, job in zip(scenarios, outs, jobs):
            cov_m, cres, seq = covariance_trms(sc)
            res = montecarlo.finish_job(job) if job is not None else None
            s = _summary(sc, cov_m, index_trms(sc), res, out)
            if recording and sc.outputs.recording and job is not None:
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
                 force=False, recording=True):
    """Covariance, Monte-Carlo (unless ``mc`` is false or runs = 0), index and the recording;
    a summary dict."""
    return run_scenarios([sc], [out], mc, workers, cluster, progress, force, recording)[0]


def record(out):
    """Rebuild ``out/recording.rrd`` from the finished results in ``out`` (no simulation):
    the scenario stored there, its batch files, and the covariance (recomputed: it is
    deterministic).  Returns the summary dict."""
    out = Path(out)
    if not (out / "scenario.yaml").is_file():  # (the lock would create the folder)
        raise storage.OutputError(f"{out}: no results here (no scenario.yaml)")
    with storage.FolderLock(out):
        sc, res = montecarlo.load_result(out)
        cov_m, cres, seq = covariance_trms(sc)
        s = _summary(sc, cov_m, index_trms(sc), res, out)
        _record(sc, out, s, res, cres, seq)
    return s


def table4_scenarios():
    """[(row, Scenario)] of scenarios/table4, in row order."""
    files = sorted(glob.glob(str(SCENARIO_DIR / "table4" / "row*.yaml")))
    return [(int(Path(f).name[3]), load(f)) for f in files]


def table4(runs=16, out="results/table4", reports="reports", workers=None, cluster="processes",
           progress=True, force=False, figures=True):
    """Every row and both error sets: the Monte-Carlo (all batches on one executor), then the
    report (``report.table4_report``: covariance, table, figures).  Returns the rows."""
    from .report import table4_report
    workers = workers or os.cpu_count() or 1
    if runs > 0:
        with montecarlo.held() as jobs:
            for row, base in table4_scenarios():
                for which in ("section4", "all"):
                    jobs.append(montecarlo.prepare_job(
                        base.with_errors_set(which).with_analysis(runs=runs),
                        Path(out) / f"row{row}_{which}", workers, force=force))
            montecarlo.execute(jobs, workers, cluster, progress)
            for job in jobs:
                montecarlo.finish_job(job)
    # covariance only: results of an earlier Monte-Carlo must not be mixed in
    if runs == 0:
        return table4_report(None, reports, figures)
    return _finishing("report", out, f"insbench report --results {out} --reports {reports}",
                      lambda: table4_report(out, reports, figures))


def _rms(x):
    return float(np.sqrt(np.mean(np.square(x))))


def write_table4(rows, reports="reports", figures=None):
    """reports/table4.csv and reports/table4.md, side by side with the paper.

    ``figures``: the 24 h values of Figs 2-4 (``report.index_figures``), to report where the
    paper's printed equations change a number."""
    rep = Path(reports)
    rep.mkdir(parents=True, exist_ok=True)
    df = pd.DataFrame(rows)
    storage.write_atomic(rep / "table4.csv", lambda p: df.to_csv(p, index=False))
    lines = ["# Table 4 reproduced: 24 h TRMS (nmi), 36 deg N, 1 h alignment at heading 0", "",
             "Regenerate: `insbench table4 --runs N` (or `insbench report` from existing results).", "",
             "| row | errors | paper | covariance | cov / paper - 1 | Monte-Carlo | MC s.e. | runs |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        mc = "-" if r["monte_carlo_nmi"] is None else f"{r['monte_carlo_nmi']:.3f}"
        se = "-" if r["monte_carlo_stderr_nmi"] is None else f"{r['monte_carlo_stderr_nmi']:.3f}"
        lines.append(f"| {r['row']} | {r['errors']} | {r['paper_nmi']:.2f} | "
                     f"{r['covariance_nmi']:.3f} | {100 * r['covariance_vs_paper']:+.1f} % | "
                     f"{mc} | {se} | {r['runs']} |")
    for which in ("section4", "all"):
        sel = [r for r in rows if r["errors"] == which]
        if sel:
            p, c = _rms([r["paper_nmi"] for r in sel]), _rms([r["covariance_nmi"] for r in sel])
            mcs = [r["monte_carlo_nmi"] for r in sel if r["monte_carlo_nmi"] is not None]
            mc = f"{_rms(mcs):.3f}" if len(mcs) == len(sel) else "-"
            lines.append(f"| RMS | {which} | {p:.2f} | {c:.3f} | {100 * (c / p - 1):+.1f} % | "
                         f"{mc} | | |")
    lines += ["", "Readings of the paper's wording (turn rates, the sense of rotation of rows 4 and 6, "
              "the swing wave, the alignment aiding) are stated in each scenario file "
              "(`scenarios/table4/`); the all-errors scale factors and misalignments are cited there."]
    if figures:
        f2, f3, f4 = (figures[k] for k in ("fig2_eq51.png", "fig3_eq48.png", "fig4_eq58.png"))
        lines += ["", "## Figures", "",
                  "![Fig 2](fig2_eq51.png) ![Fig 3](fig3_eq48.png) ![Fig 4](fig4_eq58.png)", "",
                  "![Fig 5](fig5_spec_24h.png)", "",
                  " ".join(f"![row {r}](table4_row{r}.png)" for r in range(1, 8)), "",
                  "## Where the paper's misprints change a number", "",
                  f"- Fig 2 (biases only, 0.001 deg/h, 50 ug, 24 h): eq (51) as printed gives "
                  f"{f2['printed']:.3f} nmi, corrected {f2['index']:.3f} nmi, covariance "
                  f"{f2['covariance']:.3f} nmi (the printed accelerometer term is half of eqs 49-50).",
                  f"- Fig 3 (eq 48): {f3['index']:.3f} nmi, covariance {f3['covariance']:.3f} nmi "
                  "(eq 48 as printed is right although eq 46 is misprinted).",
                  f"- Fig 4 (eq 58): {f4['index']:.3f} nmi, covariance {f4['covariance']:.3f} nmi "
                  "(eqs 52-57 print each axis sqrt(2) too large; eq 58 is right).",
                  "- Section 4: the 0.0011 deg/h spec follows from eq (48) + eq (58); the eqs (51) + (58) "
                  "the text names give 0.00115 deg/h (`insbench spec --method 51+58`).",
                  "- Details and the Table 2 misprints: `docs/error-model.md`."]
    text = "\n".join(lines) + "\n"
    storage.write_atomic(rep / "table4.md", lambda p: p.write_text(text))
    return text
