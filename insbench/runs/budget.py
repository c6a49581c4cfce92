"""A scenario's error budget: which source spends how much of the TRMS and of the position
error, as a table, a JSON document and a bar chart.

The arithmetic is ``estimation.budget``'s (each independent source's share of the
covariance, exactly additive); this module picks the scenario's settings, the epoch T, and
turns the shares into what a user reads: per source its TRMS^2 over [0, T] [nmi^2], its
share of the total TRMS^2, and its share of the horizontal position variance at T.
"""

import numpy as np

from insbench import units as u
from insbench.estimation import budget
from insbench.scenario import Scenario
from insbench.timing import whole


class BudgetError(ValueError):
    """A scenario or an epoch the budget cannot be made for (one line for the user)."""


def scenario_budget(sc: Scenario, align="filter"):
    """``estimation.budget.analyse`` (or ``analyse_aided``, ``aided_budget``) with the
    scenario's settings (those of its covariance analysis, ``study.covariance_trms``)."""
    if sc.aiding is not None:
        if align != "filter":
            raise BudgetError(f"--align {align}: an aided scenario's budget follows its alignment "
                              f"filter into the aided navigation (--align filter)")
        return aided_budget(sc)
    return budget.analyse(sc.trajectory(), sc.imu_spec(), sc.alignment_config(), sc.navigate_s,
                          sc.analysis.covariance_step_s, align, sc.vertical(), sc.tuning(),
                          sc.table_schedule())


def aided_budget(sc: Scenario):
    """``estimation.budget.analyse_aided`` with the scenario's aids (run 0's schedule, H and R
    along the truth, as ``study.aided_covariance``)."""
    from insbench.estimation import alignment, errormodel
    from insbench.runs.worker import _aid_models
    traj, spec, config = sc.trajectory(), sc.imu_spec(), sc.alignment_config()
    layout_f, _ = alignment.filter_layout(errormodel.StateLayout.from_spec(spec), config)
    models = _aid_models(sc, traj, [0])(0, layout_f)
    return budget.analyse_aided(traj, spec, config, sc.timing(), sc.aiding.interval_s, models,
                                list(sc.aiding.present()), sc.vertical(), sc.tuning())


def epoch(b: budget.Budget, hours=None):
    """The index of the budget's epoch T hours after the alignment (default: the end)."""
    if hours is None:
        return len(b.t) - 1
    step = b.t[1] - b.t[0]
    try:
        k = whole(hours * u.HOUR, step, "--at-hours", f"the scenario's covariance steps ({step:g} s)")
    except ValueError as e:
        raise BudgetError(str(e)) from None
    if k >= len(b.t):
        raise BudgetError(f"--at-hours: expected at most the navigation duration, "
                          f"{(b.t[-1] - b.t[0]) / u.HOUR:g} h, got {hours:g}")
    return k


def document(sc: Scenario, b: budget.Budget, hours=None):
    """The JSON-able budget at T: {"scenario", "hours", "total_trms_nmi",
    "total_position_rms_nmi", "sources": [{"name", "key", "trms2_nmi2", "share",
    "position_ms_nmi2", "position_share"}]} sorted by share; the trms2_nmi2 add up to
    total_trms_nmi squared, the position_ms_nmi2 to total_position_rms_nmi squared."""
    k = epoch(b, hours)
    trms2 = b.trms2_at(k) / u.NMI ** 2
    pos = b.horizontal_ms[:, k] / u.NMI ** 2
    total, total_pos = float(trms2.sum()), float(pos.sum())
    order = np.argsort(-trms2, kind="stable")
    return {"scenario": sc.name, "hours": float((b.t[k] - b.t[0]) / u.HOUR),
            "total_trms_nmi": float(np.sqrt(total)), "total_position_rms_nmi": float(np.sqrt(total_pos)),
            "sources": [{"name": b.names[i], "key": b.keys[i], "trms2_nmi2": float(trms2[i]),
                         "share": float(trms2[i] / total), "position_ms_nmi2": float(pos[i]),
                         "position_share": float(pos[i] / total_pos)} for i in order]}


def by_key(doc):
    """{key: share of TRMS^2}: the document's sources summed per scenario key (axes together)."""
    out = {}
    for s in doc["sources"]:
        out[s["key"]] = out.get(s["key"], 0.0) + s["share"]
    return dict(sorted(out.items(), key=lambda kv: -kv[1]))


def table(doc, smallest=1e-4):
    """The budget as text: one line per source (sources below ``smallest`` of the total
    summed into one line)."""
    lines = [f"{doc['scenario']}: error budget at T = {doc['hours']:g} h after the alignment",
             f"  TRMS over [0, T] {doc['total_trms_nmi']:.4f} nmi, RMS horizontal position error "
             f"at T {doc['total_position_rms_nmi']:.4f} nmi",
             f"  {'source':<34} {'TRMS^2 share':>12} {'TRMS^2 [nmi^2]':>15} {'position share':>15}"]
    rest = [s for s in doc["sources"] if s["share"] < smallest]
    for s in doc["sources"]:
        if s["share"] >= smallest:
            lines.append(f"  {s['name']:<34} {100 * s['share']:11.2f}% {s['trms2_nmi2']:15.4g} "
                         f"{100 * s['position_share']:14.2f}%")
    if rest:
        lines.append(f"  {f'{len(rest)} source(s) below {100 * smallest:g} %':<34} "
                     f"{100 * sum(s['share'] for s in rest):11.2f}% "
                     f"{sum(s['trms2_nmi2'] for s in rest):15.4g} "
                     f"{100 * sum(s['position_share'] for s in rest):14.2f}%")
    return "\n".join(lines)


#: how many sources the bar chart names (the rest summed into one bar)
FIGURE_SOURCES = 14


def figure_bars(doc):
    """(labels, shares): the chart's bars, the largest ``FIGURE_SOURCES`` sources, then the
    others summed."""
    s = doc["sources"]
    labels = [x["name"] for x in s[:FIGURE_SOURCES]]
    shares = [x["share"] for x in s[:FIGURE_SOURCES]]
    if len(s) > FIGURE_SOURCES:
        labels.append(f"{len(s) - FIGURE_SOURCES} other sources")
        shares.append(sum(x["share"] for x in s[FIGURE_SOURCES:]))
    return labels, shares


def write(out, doc):
    """out/budget.json, budget.md (the table) and budget.png (the bar chart), each written
    whole or not at all."""
    import json
    from insbench.outputs import figures
    from insbench.runs.storage import write_atomic
    out.mkdir(parents=True, exist_ok=True)
    write_atomic(out / "budget.json", lambda p: p.write_text(json.dumps(doc, indent=1)))
    write_atomic(out / "budget.md", lambda p: p.write_text("```\n" + table(doc) + "\n```\n"))
    labels, shares = figure_bars(doc)
    figures.budget_figure(out / "budget.png", f"{doc['scenario']}: error budget, T = {doc['hours']:g} h",
                          labels, shares, f"TRMS {doc['total_trms_nmi']:.4f} nmi; RMS position "
                          f"error at T {doc['total_position_rms_nmi']:.4f} nmi")


def table4_budgets(hours=None):
    """[(row, error set, budget document)] of every Table 4 row with both error sets."""
    from insbench.runs.table4 import ERROR_SETS, table4_scenarios
    out = []
    for row, base in table4_scenarios():
        for which in ERROR_SETS:
            sc = base.with_errors_set(which)
            out.append((row, which, document(sc, scenario_budget(sc), hours)))
    return out


#: what the rows' differences from row 1 mean (the numbers are in the table this heads)
AGAINST_ROW1 = """Row 1 aligns and navigates at heading 0. At rest the alignment books each source's
equilibrium into the attitude: levelling leaves a tilt that cancels the horizontal
accelerometer bias (and the misalignments that couple g into a horizontal axis),
gyrocompassing a heading error that cancels the east gyro bias. Those sources have no
share in row 1. A ship that turns after the alignment keeps the attitude errors but turns
the sensors' errors with it: after 180 deg (row 2 at once, row 7 over an hour) they add
instead of cancelling. Row 2's and row 7's excess over row 1 is those lines: the east gyro
bias (body y), the accelerometer biases and, with every error term, the accelerometer
misalignments yz and xz. Rows 3, 4 and 6 keep turning: the body-x gyro bias (north at
the alignment), the largest line of row 1, is modulated and shrinks, while the east bias
no longer cancels and grows; row 5 only swings by 30 deg and moves little."""


def _against_row1(budgets, top=4):
    """The Markdown section: per row and error set, the change of TRMS^2 against row 1 and
    the sources that make most of it."""
    first = {w: doc for r, w, doc in budgets if r == 1}
    if not first:
        return []
    lines = ["## Against row 1: what a manoeuvre after the alignment adds", "", AGAINST_ROW1, "",
             "| row | errors | TRMS [nmi] | change of TRMS^2 [nmi^2] | the sources that change most [nmi^2] |",
             "|---|---|---|---|---|"]
    for r, w, doc in budgets:
        if r == 1:
            continue
        base = {s["name"]: s["trms2_nmi2"] for s in first[w]["sources"]}
        delta = sorted(((s["trms2_nmi2"] - base.get(s["name"], 0.0), s["name"]) for s in doc["sources"]),
                       key=lambda x: -abs(x[0]))
        change = doc["total_trms_nmi"] ** 2 - first[w]["total_trms_nmi"] ** 2
        lines.append(f"| {r} | {w} | {doc['total_trms_nmi']:.4f} | {change:+.4f} | "
                     + ", ".join(f"{n} {d:+.4f}" for d, n in delta[:top]) + " |")
    return lines + [""]


def table4_figure(path, budgets):
    """reports/table4_budget.png: a bar per row and error set, split by error term."""
    from insbench.outputs import figures
    keys = {}
    for _, _, doc in budgets:
        for k, v in by_key(doc).items():
            keys[k] = keys.get(k, 0.0) + v
    order = sorted(keys, key=lambda k: -keys[k])
    groups = {k: [by_key(doc).get(k, 0.0) for _, _, doc in budgets] for k in order}
    labels = [f"row {r}, {w} ({doc['total_trms_nmi']:.3f} nmi)" for r, w, doc in budgets]
    figures.stacked_budget_figure(path, "Table 4: each error term's share of the 24 h TRMS^2 "
                                  "(covariance, the alignment filter)", labels, groups)


def table4_markdown(budgets, top=6):
    """reports/table4_budget.md: per row and error set, the total and the largest sources
    (per scenario key, the axes together; then per axis)."""
    lines = ["# Table 4: the error budget of every row", "",
             "Made by `insbench budget --table4` (`insbench/runs/budget.py`, the arithmetic in",
             "`insbench/estimation/budget.py`): each independent source's share of the 24 h TRMS^2",
             "of the covariance analysis, the alignment filter carrying each source into the",
             "attitude errors under its own name. Shares add up to 100 % exactly.", "",
             "![each error term's share per row](table4_budget.png)", ""]
    lines += _against_row1(budgets)
    for row, which, doc in budgets:
        keys = by_key(doc)
        lines += [f"## Row {row}, {which} errors: TRMS {doc['total_trms_nmi']:.4f} nmi", "",
                  "| error term (all axes) | share of TRMS^2 |", "|---|---|"]
        lines += [f"| {k} | {100 * v:.1f} % |" for k, v in list(keys.items())[:top]]
        lines += ["", "| source | share of TRMS^2 | share of the position variance at 24 h |",
                  "|---|---|---|"]
        lines += [f"| {s['name']} | {100 * s['share']:.1f} % | {100 * s['position_share']:.1f} % |"
                  for s in doc["sources"][:top]]
        lines.append("")
    return "\n".join(lines)


def rotation_scenarios():
    """[(file name, scenario)] of scenarios/rotation, in name order."""
    from insbench.runs.table4 import SCENARIO_DIR
    from insbench.scenario import load
    return [(p.name, load(p)) for p in sorted((SCENARIO_DIR / "rotation").glob("*.yaml"))]


def rotation_budgets(hours=None):
    """[(file name, budget document with the table, the same without it)] of every scenario
    in scenarios/rotation (issue 17: rotation modulation, by the covariance)."""
    out = []
    for name, sc in rotation_scenarios():
        still = sc.model_copy(update={"turntable": None})
        out.append((name, document(sc, scenario_budget(sc), hours),
                    document(still, scenario_budget(still), hours)))
    return out


def rotation_monte_carlo(runs, results, workers=None, force=False):
    """{file name: the run's summary ``trms_nmi`` (covariance, monte_carlo, its standard
    error)} of every rotation scenario with ``runs`` runs, its results in results/<stem>
    (``study.run_scenarios``: one executor for all, no recordings)."""
    from pathlib import Path
    from insbench.runs import study
    items = rotation_scenarios()
    outs = [Path(results) / Path(name).stem for name, _ in items]
    summaries = study.run_scenarios([sc.with_analysis(runs=runs) for _, sc in items], outs,
                                    workers=workers, force=force, recording=False)
    return {name: dict(s["trms_nmi"], runs=runs) for (name, _), s in zip(items, summaries)}


#: what the rotation report's numbers show (written beside them)
ROTATION_NOTES = """The table is stopped at its zero position for the coarse alignment (levelling and
gyrocompassing take fixed biases) and turns from the start of the fine alignment on; the
fine filter estimates the gyro and the accelerometer biases, which the turning makes
observable (`filter_states: [b_g, b_a]` in each file, also in its "without" case).
Turning modulates the sensor errors it turns: about the vertical the horizontal gyro and
accelerometer biases average out over each table period (their part of TRMS^2 below drops
by 100x and more), and the vertical gyro's bias, along the rotation axis, is left as it
was; the dual-axis sequence modulates every axis. What stays is the vertical gyro bias
(single axis) and the angle random walk (white noise is white in any frame). Had the table
been stopped through the whole alignment, its tilt (-b_a/g) and heading (-b_E/(Omega cos L))
errors, which cancel the biases at rest, would no longer match them once the table turns
(this is why a rotating INS aligns turning). A one-way rotation also reads the table's
rate through the vertical gyro's scale factor (a heading error growing as the scale factor
times the table angle); the section-4 errors have no scale factors, and the alternating
scheme undoes it each period (tested in tests/test_turntable.py). In the Monte-Carlo the
truth's increments are those of the turning IMU (its rates and the ship's, in its axes),
integrated by the strapdown; the attitude compared is the ship's, read back through the
table's encoders (perfect here)."""


def rotation_markdown(items, top=4, mc=None):
    """reports/rotation.md: per rotation scenario, the TRMS with and without the table and the
    sources left; the gyro biases' shares with and without; with ``mc``
    (``rotation_monte_carlo``), the Monte-Carlo on the table beside the covariance."""
    lines = ["# Rotation modulation: TRMS with and without the turntable", "",
             "Made by `insbench budget --rotation" + (f" --runs {next(iter(mc.values()))['runs']}`"
                                                     if mc else "`") +
             " from `scenarios/rotation/`: the covariance analysis with the sensor errors",
             "resolved through the table (`truth/turntable.py`)" + (
                 ", and the Monte-Carlo of each scenario on its table (the truth's increments "
                 "the turning IMU's, integrated by the strapdown; the fine alignment on the "
                 "turning table)." if mc else "."), "", ROTATION_NOTES, ""]
    head = "| scenario | without [nmi] | with [nmi] | ratio |"
    if mc:
        head += " Monte-Carlo with [nmi] | MC / covariance |"
    lines += [head + " largest sources left (share of TRMS^2) |",
              "|---|---|---|---|" + ("---|---|" if mc else "") + "---|"]
    for name, on, off in items:
        left = ", ".join(f"{s['name']} {100 * s['share']:.0f} %" for s in on["sources"][:top])
        row = (f"| {name} | {off['total_trms_nmi']:.4f} | {on['total_trms_nmi']:.4f} | "
               f"{on['total_trms_nmi'] / off['total_trms_nmi']:.3f} |")
        if mc:
            m = mc[name]
            row += (f" {m['monte_carlo']:.4f} ± {m['monte_carlo_stderr']:.4f} ({m['runs']} runs) | "
                    f"{m['monte_carlo'] / m['covariance']:.3f} |")
        lines.append(row + f" {left} |")
    if mc:
        lines += ["", "± is the standard error of the Monte-Carlo TRMS (from the runs' spread); the",
                  "covariance column the budget's total (the same analysis `insbench run` reports)."]
    lines += ["", "## The gyro biases' part of TRMS^2 [nmi^2], without / with the table", "",
              "| scenario | x | y | z |", "|---|---|---|---|"]
    for name, on, off in items:
        def part(doc, axis):
            return sum(s["trms2_nmi2"] for s in doc["sources"] if s["name"] == f"gyro_bias_dph {axis}")
        lines.append(f"| {name} | " + " | ".join(f"{part(off, a):.4f} / {part(on, a):.4f}" for a in "xyz") + " |")
    return "\n".join(lines) + "\n"
