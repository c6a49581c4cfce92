"""A scenario's error budget: which source spends how much of the TRMS and of the position
error, as a table, a JSON document and a bar chart.

The arithmetic is ``estimation.budget``'s (each independent source's share of the
covariance, exactly additive); this module picks the scenario's settings, the epoch T, and
turns the shares into what a user reads: per source its TRMS^2 over [0, T] [nmi^2], its
share of the total TRMS^2, and its share of the horizontal position variance at T.
"""

import numpy as np

from insbench.errors import UserError
from insbench import units as u
from insbench.estimation import budget
from insbench.scenario import Scenario
from insbench.timing import whole


class BudgetError(UserError, ValueError):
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
    from insbench.runs.worker import aid_models
    traj, spec, config = sc.trajectory(), sc.imu_spec(), sc.alignment_config()
    layout_f, _ = alignment.filter_layout(errormodel.StateLayout.from_spec(spec), config)
    models = aid_models(sc, traj, [0])(0, layout_f)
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
    """The budget as text (``outputs.reports.budget_text``): one line per source, the sources
    below ``smallest`` of the total summed into one line."""
    from insbench.outputs import reports
    rest = [s for s in doc["sources"] if s["share"] < smallest]
    summed = {"count": len(rest), "smallest": smallest, "share": sum(s["share"] for s in rest),
              "trms2_nmi2": sum(s["trms2_nmi2"] for s in rest),
              "position_share": sum(s["position_share"] for s in rest)} if rest else None
    return reports.budget_text(doc, [s for s in doc["sources"] if s["share"] >= smallest], summed)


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
    from insbench.atomic import write_atomic
    out.mkdir(parents=True, exist_ok=True)
    write_atomic(out / "budget.json", lambda p: p.write_text(json.dumps(doc, indent=1)))
    write_atomic(out / "budget.md", lambda p: p.write_text("```\n" + table(doc) + "\n```\n"))
    labels, shares = figure_bars(doc)
    figures.budget_figure(out / "budget.png", f"{doc['scenario']}: error budget, T = {doc['hours']:g} h",
                          labels, shares, f"TRMS {doc['total_trms_nmi']:.4f} nmi; RMS position "
                          f"error at T {doc['total_position_rms_nmi']:.4f} nmi")


def table4_budgets(hours=None):
    """[(row, error set, budget document)] of every Table 4 row with both error sets."""
    from insbench.studies.table4 import ERROR_SETS, table4_scenarios
    out = []
    for row, base in table4_scenarios():
        for which in ERROR_SETS:
            sc = base.with_errors_set(which)
            out.append((row, which, document(sc, scenario_budget(sc), hours)))
    return out


def against_row1(budgets, top=4):
    """Per row and error set other than row 1, the change of TRMS^2 against row 1 [nmi^2] and
    the ``top`` sources that change most (``outputs.reports.table4_budget_markdown``); None
    without row 1."""
    first = {w: doc for r, w, doc in budgets if r == 1}
    if not first:
        return None
    out = []
    for r, w, doc in budgets:
        if r == 1:
            continue
        base = {s["name"]: s["trms2_nmi2"] for s in first[w]["sources"]}
        delta = sorted(((s["trms2_nmi2"] - base.get(s["name"], 0.0), s["name"]) for s in doc["sources"]),
                       key=lambda x: -abs(x[0]))
        out.append({"row": r, "which": w, "trms_nmi": doc["total_trms_nmi"],
                    "change": doc["total_trms_nmi"] ** 2 - first[w]["total_trms_nmi"] ** 2,
                    "changes": [(n, d) for d, n in delta[:top]]})
    return out


#: an error term's scenario key in words, for a figure's legend (others: the key, spaced)
KEY_WORDS = {"gyro_bias_dph": "gyro bias", "arw_dpsh": "gyro angle random walk",
             "gyro_gm_dph": "gyro Gauss-Markov", "gyro_sf_ppm": "gyro scale factor",
             "gyro_misalignment_arcsec": "gyro misalignment", "accel_bias_ug": "accelerometer bias",
             "vrw_ug_rthz": "velocity random walk", "accel_gm_ug": "accelerometer Gauss-Markov",
             "accel_sf_ppm": "accelerometer scale factor",
             "accel_misalignment_arcsec": "accelerometer misalignment"}
#: a term below this share in every study goes into the figure's "other" group
SMALL_SHARE = 0.01


def table4_figure(path, budgets):
    """reports/table4_budget.png: a bar per row and error set, split by error term (in words,
    ``KEY_WORDS``); the terms below ``SMALL_SHARE`` in every row summed as one."""
    from insbench.outputs import figures
    keys = {}
    for _, _, doc in budgets:
        for k, v in by_key(doc).items():
            keys[k] = keys.get(k, 0.0) + v
    order = sorted(keys, key=lambda k: -keys[k])
    shares = {k: [by_key(doc).get(k, 0.0) for _, _, doc in budgets] for k in order}
    small = [k for k in order if max(shares[k]) < SMALL_SHARE]
    groups = {KEY_WORDS.get(k, k.replace("_", " ")): shares[k] for k in order if k not in small}
    if small:
        groups[f"other ({len(small)} terms, each below {100 * SMALL_SHARE:g} % in every row)"] = [
            sum(shares[k][i] for k in small) for i in range(len(budgets))]
    labels = [f"row {r}, {w} ({doc['total_trms_nmi']:.3f} nmi)" for r, w, doc in budgets]
    figures.stacked_budget_figure(path, "Table 4: each error term's share of the 24 h TRMS^2 "
                                  "(covariance, the alignment filter)", labels, groups)


def table4_markdown(budgets, top=6):
    """reports/table4_budget.md (``outputs.reports.table4_budget_markdown``): per row and
    error set, the total and the ``top`` largest sources (per scenario key, the axes
    together; then per axis), after the rows' change against row 1."""
    from insbench.outputs import reports
    rows = [{"row": row, "which": which, "trms_nmi": doc["total_trms_nmi"],
             "keys": list(by_key(doc).items())[:top], "sources": doc["sources"][:top]}
            for row, which, doc in budgets]
    return reports.table4_budget_markdown(rows, against_row1(budgets))


def rotation_scenarios():
    """[(file name, scenario)] of scenarios/rotation, in name order."""
    from insbench.studies.table4 import SCENARIO_DIR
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
    from insbench.studies import study
    items = rotation_scenarios()
    outs = [Path(results) / Path(name).stem for name, _ in items]
    summaries = study.run_scenarios([sc.with_analysis(runs=runs) for _, sc in items], outs,
                                    workers=workers, force=force, recording=False)
    return {name: dict(s["trms_nmi"], runs=runs) for (name, _), s in zip(items, summaries)}


def rotation_markdown(items, top=4, mc=None):
    """reports/rotation.md (``outputs.reports.rotation_markdown``): per rotation scenario, the
    TRMS with and without the table and the ``top`` sources left; the gyro biases' shares
    with and without; with ``mc`` (``rotation_monte_carlo``), the Monte-Carlo on the table
    beside the covariance."""
    from insbench.outputs import reports

    def gyro_bias(doc, axis):
        return sum(s["trms2_nmi2"] for s in doc["sources"] if s["name"] == f"gyro_bias_dph {axis}")
    rows = []
    for name, on, off in items:
        r = {"name": name, "without": off["total_trms_nmi"], "with": on["total_trms_nmi"],
             "ratio": on["total_trms_nmi"] / off["total_trms_nmi"],
             "left": [(s["name"], s["share"]) for s in on["sources"][:top]],
             "gyro_bias": {a: (gyro_bias(off, a), gyro_bias(on, a)) for a in "xyz"}}
        if mc:
            m = mc[name]
            r["mc"] = {**m, "ratio": m["monte_carlo"] / m["covariance"]}
        rows.append(r)
    return reports.rotation_markdown(rows, next(iter(mc.values()))["runs"] if mc else None)


def gravity_scenarios():
    """[(file name, scenario)] of scenarios/gravity, in name order."""
    from insbench.studies.table4 import SCENARIO_DIR
    from insbench.scenario import load
    return [(p.name, load(p)) for p in sorted((SCENARIO_DIR / "gravity").glob("*.yaml"))]


#: the gyro terms the gravity report solves for (tied, as the paper: the same number in deg/h
#: and deg/sqrt(h))
GRAVITY_SPEC_KEYS = ("gyro_bias_dph", "arw_dpsh")


def _gyro_for(sc, target_nmi):
    """The gyro (``GRAVITY_SPEC_KEYS``, tied) that meets ``target_nmi`` TRMS over the
    scenario's navigation (``studies.spec.solve``), or the one line saying why none does."""
    from insbench.studies import spec
    try:
        return spec.solve(sc, target_nmi * u.NMI, sc.navigation.duration_h, GRAVITY_SPEC_KEYS)["values"]
    except spec.SpecError as e:
        return str(e)


def gravity_rows(items=None, target_nmi=1.0):
    """Per scenario of scenarios/gravity (or ``items``, [(name, scenario)]) a dict: its budget
    with the field (``on``) and the same scenario without it (``off``: normal gravity the
    truth), the field's share of TRMS^2 (the sources keyed ``gravity``), and the gyro that
    meets ``target_nmi`` over its navigation with and without the field (``gyro_on``,
    ``gyro_off``: values, or why there is none)."""
    rows, off_cache = [], {}
    for name, sc in (gravity_scenarios() if items is None else items):
        off = sc.model_copy(update={"gravity": None})
        key = off.model_copy(update={"name": "", "description": ""}).sha256()  # the numbers
        if key not in off_cache:  # a compensated scenario shares its field-free twin
            off_cache[key] = (document(off, scenario_budget(off)), _gyro_for(off, target_nmi))
        on = document(sc, scenario_budget(sc))
        share = sum(s["trms2_nmi2"] for s in on["sources"] if s["key"] == budget.GRAVITY_KEY)
        rows.append({"name": name, "hours": sc.navigation.duration_h, "on": on, "off": off_cache[key][0],
                     "gravity_share": share / on["total_trms_nmi"] ** 2,
                     "gravity_trms2_nmi2": share,
                     "gyro_on": _gyro_for(sc, target_nmi), "gyro_off": off_cache[key][1]})
    return rows


def gravity_markdown(rows, target_nmi=1.0):
    """reports/gravity.md (``outputs.reports.gravity_markdown``) of ``gravity_rows``."""
    from insbench.outputs import reports
    return reports.gravity_markdown(rows, target_nmi)
