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

from . import index as ix, metrics, montecarlo, run, units as u
from .scenario import Scenario, load

#: the paper's Table 4 (nmi, 24 h TRMS): row -> (section-4 errors, all errors)
PAPER_TABLE4 = {1: (0.95, 0.98), 2: (1.04, 1.10), 3: (0.83, 0.87), 4: (0.89, 0.92),
                5: (0.92, 0.94), 6: (0.97, 1.01), 7: (1.09, 1.14)}
SCENARIO_DIR = Path(__file__).resolve().parent.parent / "scenarios"


def covariance_trms(sc: Scenario, alignment="filter"):
    res, _ = run.covariance_run(sc.trajectory(), sc.imu_spec(), sc.alignment_config(),
                                sc.navigate_s, sc.analysis.covariance_step_s, alignment)
    return float(metrics.covariance_trms_curve(res.P_ne[:, 0, 0], res.P_ne[:, 1, 1])[-1]), res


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
        summary["trms_nmi"]["monte_carlo"] = res.trms_m / u.NMI
        summary["trms_nmi"]["monte_carlo_stderr"] = res.trms_stderr_m / u.NMI
        summary["outputs"] = {k: str(out / f) for k, f in (
            ("runs", "runs.parquet"), ("envelopes", "envelopes.parquet"),
            ("scenario", "scenario.yaml"), ("summary", "summary.json"))}
        montecarlo._write_atomic(out / "summary.json",
                                 lambda p: p.write_text(json.dumps(summary, indent=1) + "\n"))
    return summary


def run_scenarios(scenarios, outs, mc=True, workers=None, cluster="processes", progress=True,
                  force=False):
    """Covariance, Monte-Carlo (all scenarios' batches on one executor) and index; summaries."""
    outs = [Path(o) for o in outs]
    workers = workers or os.cpu_count() or 1
    jobs = [montecarlo.prepare_job(sc, o, sc.analysis.workers or workers, force=force)
            if mc and sc.analysis.runs > 0 else None for sc, o in zip(scenarios, outs)]
    live = [j for j in jobs if j is not None]
    if live:
        montecarlo.execute(live, workers, cluster, progress)
    summaries = []
    for sc, out, job in zip(scenarios, outs, jobs):
        cov_m, _ = covariance_trms(sc)
        res = montecarlo.finish_job(job) if job is not None else None
        summaries.append(_summary(sc, cov_m, index_trms(sc), res, out))
    return summaries


def run_scenario(sc: Scenario, out, mc=True, workers=None, cluster="processes", progress=True,
                 force=False):
    """Covariance, Monte-Carlo (unless ``mc`` is false or runs = 0) and index; a summary dict."""
    return run_scenarios([sc], [out], mc, workers, cluster, progress, force)[0]


def table4_scenarios():
    """[(row, Scenario)] of scenarios/table4, in row order."""
    files = sorted(glob.glob(str(SCENARIO_DIR / "table4" / "row*.yaml")))
    return [(int(Path(f).name[3]), load(f)) for f in files]


def table4(runs=16, out="results/table4", reports="reports", workers=None, cluster="processes",
           progress=True, force=False):
    """Every row and both error sets; writes reports/table4.md and .csv; returns the rows."""
    cases = [(row, which, base.with_errors_set(which).with_analysis(runs=runs))
             for row, base in table4_scenarios() for which in ("section4", "all")]
    summaries = run_scenarios([c[2] for c in cases],
                              [Path(out) / f"row{row}_{which}" for row, which, _ in cases],
                              mc=runs > 0, workers=workers, cluster=cluster, progress=progress,
                              force=force)
    rows = []
    for (row, which, sc), s in zip(cases, summaries):
        t = s["trms_nmi"]
        paper = PAPER_TABLE4[row][which == "all"]
        rows.append({"row": row, "errors": which, "paper_nmi": paper,
                     "covariance_nmi": t["covariance"], "monte_carlo_nmi": t["monte_carlo"],
                     "monte_carlo_stderr_nmi": t["monte_carlo_stderr"], "runs": s["runs"],
                     "covariance_vs_paper": t["covariance"] / paper - 1.0, "scenario": sc.name})
    write_table4(rows, reports)
    return rows


def _rms(x):
    return float(np.sqrt(np.mean(np.square(x))))


def write_table4(rows, reports="reports"):
    """reports/table4.csv and reports/table4.md, side by side with the paper."""
    rep = Path(reports)
    rep.mkdir(parents=True, exist_ok=True)
    df = pd.DataFrame(rows)
    montecarlo._write_atomic(rep / "table4.csv", lambda p: df.to_csv(p, index=False))
    lines = ["# Table 4 reproduced: 24 h TRMS (nmi), 36 deg N, 1 h alignment at heading 0", "",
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
    lines += ["", "Readings of the paper's wording are in each scenario file "
              "(scenarios/table4/); the all-errors values are cited there."]
    text = "\n".join(lines) + "\n"
    montecarlo._write_atomic(rep / "table4.md", lambda p: p.write_text(text))
    return text
