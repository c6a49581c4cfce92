"""The paper's Table 4 and Figs 2-5 reproduced: the rows' Monte-Carlo, covariance and index.

``table4`` runs every row with both error sets (all batches on one executor), then
``table4_report`` rebuilds the rows from the results on disk and the covariance
(recomputed: it is deterministic), so ``insbench report`` and ``insbench table4`` give the
same numbers.  The figures' curves are computed here (``index_figure_cases``) and drawn by
``outputs.figures``; the table is written by ``outputs.tables``.
"""

import glob
import os
from pathlib import Path

import numpy as np

from insbench import earth, paper, units as u
from insbench.analysis import index
from insbench.estimation import covariance, errormodel
from insbench.outputs import figures, tables
from insbench.runs import montecarlo
from insbench.runs.progress import Series, step
from insbench.studies import covariance_cache
from insbench.studies.study import finishing, covariance_trms, record_result
from insbench.scenario import load
from insbench.sensors.imu_errors import ImuSpec
from insbench.truth.motions import table4_motions
from insbench.truth.trajectory import Trajectory

SCENARIO_DIR = Path(__file__).resolve().parent.parent.parent / "scenarios"
ERROR_SETS = ("section4", "all")
#: where ``table4`` and ``report`` write unless told (not the committed ``reports/``)
REPORTS = "results/table4/reports"


def held_runs(reports):
    """The fewest Monte-Carlo runs of a row in ``reports``/table4.csv (0: covariance only),
    or None where there is no table."""
    import csv
    path = Path(reports) / "table4.csv"
    if not path.is_file():
        return None
    with open(path, newline="") as f:
        runs = [int(r["runs"]) for r in csv.DictReader(f)]
    return min(runs) if runs else None


def check_reports(reports, runs, force=False):
    """Refuse (``storage.OutputError``, one line) to replace a Table 4 made with more runs
    than ``runs``, unless ``force``: a report never silently loses its Monte-Carlo."""
    from insbench.runs.storage import OutputError
    held = held_runs(reports)
    if held is not None and runs < held and not force:
        raise OutputError(f"{Path(reports) / 'table4.md'} holds a Table 4 of {held} runs per row; "
                          f"this would replace it with {runs} ({'covariance only' if runs == 0 else 'runs'}): "
                          f"--force to replace it, or --reports DIR for another folder")


def table4_scenarios():
    """[(row, Scenario)] of scenarios/table4, in row order."""
    files = sorted(glob.glob(str(SCENARIO_DIR / "table4" / "row*.yaml")))
    return [(int(Path(f).name[3]), load(f)) for f in files]


def table4(runs=16, out="results/table4", reports=REPORTS, workers=None, cluster="processes",
           progress=True, force=False, figures=True, recordings=True):
    """Every row and both error sets: the Monte-Carlo (all batches on one executor), then the
    report (``table4_report``: covariance, table, figures).  Returns the rows.  A Table 4 in
    ``reports`` made with more runs is not replaced unless ``force`` (``check_reports``)."""
    check_reports(reports, runs, force)
    workers = workers or os.cpu_count() or 1
    if runs > 0:
        with montecarlo.held() as jobs:
            for row, base in table4_scenarios():
                for which in ERROR_SETS:
                    jobs.append(montecarlo.prepare_job(
                        base.with_errors_set(which).with_analysis(runs=runs),
                        Path(out) / f"row{row}_{which}", workers, force=force))
            montecarlo.execute(jobs, workers, cluster, progress)
            for job in jobs:
                montecarlo.finish_job(job)
    # covariance only: results of an earlier Monte-Carlo must not be mixed in
    if runs == 0:
        return table4_report(None, reports, figures, force)
    return finishing("report", out, f"insbench report --results {out} --reports {reports}",
                      lambda: table4_report(out, reports, figures, force, recordings))


def table4_report(results="results/table4", reports=REPORTS, draw=True, force=False, recordings=True):
    """Rows of Table 4 from the results on disk plus the covariance; writes md, csv, PNGs,
    and (``recordings``) in each row's results folder its ``summary.json`` (its verdict) and
    ``recording.rrd`` (``study.record_result``), after the table (a recording that fails
    loses no table).

    ``results=None``: covariance only.  Nothing is written where ``reports`` holds a Table 4
    of more runs than the results have, unless ``force`` (``check_reports``)."""
    rep = Path(reports)
    if results is None or not all((Path(results) / f"row{row}_{w}" / "scenario.yaml").exists()
                                  for row, _ in table4_scenarios() for w in ERROR_SETS):
        check_reports(rep, 0, force)  # some row has no Monte-Carlo: refuse before the work
    cases = []
    for row, base in table4_scenarios():  # every row's results read (or refused) first
        for which in ERROR_SETS:
            sc, mc = base.with_errors_set(which), None
            out = None if results is None else Path(results) / f"row{row}_{which}"
            if out is not None and (out / "scenario.yaml").exists():
                # each run id counted once, whatever the splits on disk; a row whose runs
                # are not all there (an interrupted table4, a damaged batch) is refused
                sc, mc = montecarlo.load_result(out)
            else:
                out = None  # (no results folder: nothing to cache the covariance in)
            cases.append((row, which, sc, mc, out))
    check_reports(rep, min(0 if mc is None else mc.n for *_, mc, _ in cases), force)
    keys = [covariance_cache.key(sc) for _, _, sc, _, _ in cases]
    cached = [out is not None and covariance_cache.holds(out, key)
              for (*_, out), key in zip(cases, keys)]
    series = Series(cached.count(False))  # (the covariances read one at a time, below)
    rows, drawn, recorded = [], [], []
    for (row, which, sc, mc, out), key, ready in zip(cases, keys, cached):
        cres, seq = (covariance_cache.load(out, key) if ready else None) or (None, None)
        if cres is None:
            series.total += ready  # (a cache file that turned out unreadable)
            with series.step(f"covariance analysis of Table 4 row {row}, {which} errors"):
                _, cres, seq = covariance_trms(sc)
            if out is not None:
                covariance_cache.keep(out, key, cres, seq)
        if mc is not None and recordings and sc.outputs.recording:
            recorded.append((sc, out, mc, cres, seq))
        cov_m = cres.trms
        published = paper.TABLE4_NMI[row][which == "all"]
        rows.append({"row": row, "errors": which, "paper_nmi": published,
                     "covariance_nmi": cov_m / u.NMI,
                     "monte_carlo_nmi": None if mc is None else mc.trms_m / u.NMI,
                     "monte_carlo_stderr_nmi": None if mc is None else mc.trms_stderr_m / u.NMI,
                     "runs": 0 if mc is None else mc.n,
                     "covariance_vs_paper": cov_m / u.NMI / published - 1.0, "scenario": sc.name})
        if draw and which == "section4":
            drawn.append((row, sc, cres, mc))
    rep.mkdir(parents=True, exist_ok=True)
    with step(f"figures and table in {rep}"):
        _draw(rep, drawn, rows, draw)
    written = Series(len(recorded))
    for sc, out, mc, cres, seq in recorded:  # each row's summary and recording in its folder
        with written.step(f"summary and recording of {out}"):
            record_result(sc, out, mc, cres, seq)
    return rows


def _draw(rep, drawn, rows, draw):
    for row, sc, cres, mc in drawn:
        figures.row_figure(rep / f"table4_row{row}.png", row_figure_case(row, sc, cres, mc))
        if row == 1:
            figures.fig5(rep / "fig5_spec_24h.png", fig5_title(sc), cres)
    values = None
    if draw:
        values = {}
        for case in index_figure_cases():
            figures.index_figure(rep / case["name"], case)
            values[case["name"]] = case["at_end"]
    tables.write_table4(rows, summary_rows(rows), rep, values)


def row_figure_case(row, sc, cres, mc, shown=5):
    """What ``figures.row_figure`` draws for one row: the covariance's RMS radial, 95 %
    radial bound (``CovarianceResult.radial_bound``) and TRMS curve; the Monte-Carlo's RMS,
    95th percentile (where the scenario keeps it), TRMS curve (root of the runs' mean
    squared TRMS, ``MonteCarloResult.trms_curve_ms``) and ``shown`` runs; the paper's value."""
    t0 = cres.t[0]
    case = {"title": f"Table 4 row {row}: {sc.name.replace('table4_', '')} ({sc.errors.set.replace('section4', 'section-4')} errors, "
                     f"{sc.site.lat_deg:g} deg N)",
            "cov": {"t_h": (cres.t - t0) / 3600.0, "rms": cres.sigma["radial"],
                    "bound": cres.radial_bound(0.95), "trms": cres.trms_curve},
            "mc": None, "hours": sc.navigation.duration_h,
            "paper": paper.TABLE4_NMI[row][sc.errors.set == "all"] * u.NMI}
    if mc is not None:
        case["mc"] = {"t_h": mc.t / 3600.0, "n": mc.n, "rms": mc.envelope("radial", "rms"),
                      "p95": mc.envelope("radial", "p95") if 95.0 in sc.analysis.percentiles else None,
                      "trms": np.sqrt(mc.trms_curve_ms), "runs": mc.shown["radial"][:shown]}
    return case


def fig5_title(sc):
    """Fig 5's title: the spec, the site, and the alignment the navigation starts from."""
    a, e = sc.alignment, sc.errors.terms()
    return (f"Fig 5: section-4 spec ({e.accel_bias_ug:g} ug, {e.gyro_bias_dph:g} deg/h, "
            f"{e.arw_dpsh:g} deg/sqrt(h)), {sc.site.lat_deg:g} deg N, stationary\n"
            f"covariance analysis after the {a.duration_h:g} h {a.method} alignment ({a.coarse_s:g} s coarse; "
            f"fine: zero-velocity Kalman filter of {', '.join(a.filter_states)})")


def _rms(x):
    return float(np.sqrt(np.mean(np.square(x))))


def printed_table(rows):
    """Table 4 as ``insbench table4`` prints it: the table of table4.md without its figures."""
    return "\n".join(tables.table4_lines(rows, summary_rows(rows))).rstrip()


def summary_rows(rows):
    """Per error set, the RMS over the rows of the paper's, the covariance's and (when every
    row has one) the Monte-Carlo's TRMS [nmi]."""
    out = []
    for which in ERROR_SETS:
        sel = [r for r in rows if r["errors"] == which]
        if sel:
            mcs = [r["monte_carlo_nmi"] for r in sel if r["monte_carlo_nmi"] is not None]
            out.append({"errors": which, "paper_nmi": _rms([r["paper_nmi"] for r in sel]),
                        "covariance_nmi": _rms([r["covariance_nmi"] for r in sel]),
                        "monte_carlo_nmi": _rms(mcs) if len(mcs) == len(sel) else None})
    return out


def index_figure_cases(lat_deg=paper.LAT_DEG, hours=paper.HOURS, step=60.0):
    """Figs 2-4: per figure the covariance TRMS against T and the closed-form indices
    (corrected, and as printed where it differs), stationary, with the paper's Figs 2-4 spec.

    Returns a list of dicts: ``name`` (file), ``title``, ``t_h`` (N,) [h], ``covariance``
    (N,) [m], ``indices`` (for ``figures.index_figure``) and ``at_end`` (the values at T
    [nmi]: covariance, index, printed or None)."""
    lat, T = lat_deg * u.DEG, hours * u.HOUR
    traj = Trajectory(table4_motions(lat)["stationary"])
    fs = paper.FIG_SPEC
    dw, q, df = fs["gyro_bias_dph"] * u.DPH, fs["arw_dpsh"] * u.DPSH, fs["accel_bias_ug"] * u.UG
    bias_text = f"{fs['gyro_bias_dph']:g} deg/h, {fs['accel_bias_ug']:g} ug"
    walk_text = f"{fs['arw_dpsh']:g} deg/sqrt(h)"
    bias = ImuSpec.from_field_units(gyro_bias_dph=fs["gyro_bias_dph"], accel_bias_ug=fs["accel_bias_ug"])
    walk = ImuSpec.from_field_units(arw_dpsh=fs["arw_dpsh"])
    layout = errormodel.StateLayout.from_spec(bias)
    aligned = covariance.initial_covariance(layout, bias, covariance.independent_alignment_sigma(bias, lat))
    cases = [
        ("fig2_eq51.png", "Fig 2: sensor biases only", bias_text, "zero initial errors", bias, None,
         "eq (51)", lambda t: index.eq51(dw, df, lat, t), lambda t: index.eq51(dw, df, lat, t, printed=True)),
        ("fig3_eq48.png", "Fig 3: sensor biases and the self-alignment's attitude errors", bias_text,
         "initial tilt b_a/g, heading b_g/(Omega cos L), independent", bias, aligned,
         "eq (48)", lambda t: index.eq48(dw, df, lat, t), None),
        ("fig4_eq58.png", "Fig 4: gyro angle random walk only", walk_text, "zero initial errors", walk, None,
         "eq (58)", lambda t: index.eq58(q, lat, t), None),
    ]
    out = []
    # eqs (48) and (51) are time means over whole Earth periods with the Schuler terms
    # averaged: exact at T = 24 h (marked), read from one Schuler period on; eq (58) holds
    # for every T beyond the first Schuler period
    t_read = 2 * np.pi / earth.schuler_omega(lat)
    for name, title, spec_text, initial, spec, P0, eq, corrected, printed in cases:
        res = covariance.analyse(traj, spec, T, step, P0=P0)
        t_h = res.t / 3600.0
        keep = res.t >= t_read
        exact = "for T beyond a Schuler period" if eq == "eq (58)" else "exact at T = 24 h"
        # eq (51) is misprinted (its corrected form drawn beside the printed one); eqs (48) and
        # (58) are right as printed (``analysis.index``)
        fixed = ", corrected" if printed is not None else ""
        indices = [dict(label=f"performance index {eq}{fixed} ({exact})", t_h=t_h[keep],
                        trms=corrected(res.t[keep]), at=(hours, float(corrected(T))))]
        if printed is not None:
            indices.append(dict(label=f"performance index {eq} as printed", t_h=t_h[keep],
                                trms=printed(res.t[keep]), at=(hours, float(printed(T)))))
        out.append(dict(name=name, title=f"{title}\n({spec_text}; {lat_deg:g} deg N, stationary; "
                                         f"{initial})", t_h=t_h, covariance=res.trms_curve,
                        indices=indices,
                        at_end=dict(covariance=res.trms / u.NMI, index=float(corrected(T)) / u.NMI,
                                    printed=None if printed is None else float(printed(T)) / u.NMI)))
    return out
