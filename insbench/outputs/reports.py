"""The studies' reports as text and Markdown: the error budget, Table 4's budgets, rotation
modulation, the consistency verdicts and the filter comparison.

Each renderer formats what it is handed (numbers computed by the study: ``studies.budget``,
``studies.check``, ``studies.compare``) and computes nothing but percentages of the shares
it prints; the prose that heads a report lives here beside its table.
"""


def budget_text(doc, shown, rest=None):
    """The budget as text: one line per source of ``shown``, then ``rest`` (``count``
    sources below ``smallest`` of the total, their ``share``, ``trms2_nmi2`` and
    ``position_share`` summed) in one line."""
    lines = [f"{doc['scenario']}: error budget at T = {doc['hours']:g} h after the alignment",
             f"  TRMS over [0, T] {doc['total_trms_nmi']:.4f} nmi, RMS horizontal position error "
             f"at T {doc['total_position_rms_nmi']:.4f} nmi",
             f"  {'source':<34} {'TRMS^2 share':>12} {'TRMS^2 [nmi^2]':>15} {'position share':>15}"]
    for s in shown:
        lines.append(f"  {s['name']:<34} {100 * s['share']:11.2f}% {s['trms2_nmi2']:15.4g} "
                     f"{100 * s['position_share']:14.2f}%")
    if rest:
        below = f"{rest['count']} source(s) below {100 * rest['smallest']:g} %"
        lines.append(f"  {below:<34} "
                     f"{100 * rest['share']:11.2f}% "
                     f"{rest['trms2_nmi2']:15.4g} "
                     f"{100 * rest['position_share']:14.2f}%")
    return "\n".join(lines)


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


def table4_budget_markdown(rows, against):
    """reports/table4_budget.md.  rows: per row and error set a dict with ``row``, ``which``,
    ``trms_nmi``, ``keys`` [(scenario key, share)] and ``sources`` (budget sources), each
    list already cut to what is shown; against: the rows' change against row 1 (dicts with
    ``row``, ``which``, ``trms_nmi``, ``change`` [nmi^2] and ``changes`` [(source, change)]),
    None without row 1."""
    lines = ["# Table 4: the error budget of every row", "",
             "Made by `insbench budget --table4` (`insbench/studies/budget.py`, the arithmetic in",
             "`insbench/estimation/budget.py`): each independent source's share of the 24 h TRMS^2",
             "of the covariance analysis, the alignment filter carrying each source into the",
             "attitude errors under its own name. Shares add up to 100 % exactly.", "",
             "![each error term's share per row](table4_budget.png)", ""]
    if against is not None:
        lines += ["## Against row 1: what a manoeuvre after the alignment adds", "", AGAINST_ROW1, "",
                  "| row | errors | TRMS [nmi] | change of TRMS^2 [nmi^2] | the sources that change most [nmi^2] |",
                  "|---|---|---|---|---|"]
        for a in against:
            lines.append(f"| {a['row']} | {a['which']} | {a['trms_nmi']:.4f} | {a['change']:+.4f} | "
                         + ", ".join(f"{n} {d:+.4f}" for n, d in a["changes"]) + " |")
        lines.append("")
    for r in rows:
        lines += [f"## Row {r['row']}, {r['which']} errors: TRMS {r['trms_nmi']:.4f} nmi", "",
                  "| error term (all axes) | share of TRMS^2 |", "|---|---|"]
        lines += [f"| {k} | {100 * v:.1f} % |" for k, v in r["keys"]]
        lines += ["", "| source | share of TRMS^2 | share of the position variance at 24 h |",
                  "|---|---|---|"]
        lines += [f"| {s['name']} | {100 * s['share']:.1f} % | {100 * s['position_share']:.1f} % |"
                  for s in r["sources"]]
        lines.append("")
    return "\n".join(lines)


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
scheme undoes it each period (tested in tests/truth/test_turntable.py). In the Monte-Carlo the
truth's increments are those of the turning IMU (its rates and the ship's, in its axes),
integrated by the strapdown; the attitude compared is the ship's, read back through the
table's encoders (perfect here)."""


def rotation_markdown(rows, mc_runs=None):
    """reports/rotation.md.  rows: per rotation scenario a dict with ``name``, ``without`` and
    ``with`` (TRMS [nmi]), ``ratio``, ``left`` [(source, share)] (the largest sources left),
    ``gyro_bias`` {axis: (without, with) TRMS^2 part [nmi^2]} and, with the Monte-Carlo
    (``mc_runs`` runs per scenario), ``mc`` (``monte_carlo``, ``monte_carlo_stderr``,
    ``runs``, ``ratio`` to the covariance)."""
    mc = mc_runs is not None
    lines = ["# Rotation modulation: TRMS with and without the turntable", "",
             "Made by `insbench budget --rotation" + (f" --runs {mc_runs}`" if mc else "`") +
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
    for r in rows:
        left = ", ".join(f"{n} {100 * s:.0f} %" for n, s in r["left"])
        row = f"| {r['name']} | {r['without']:.4f} | {r['with']:.4f} | {r['ratio']:.3f} |"
        if mc:
            m = r["mc"]
            row += (f" {m['monte_carlo']:.4f} ± {m['monte_carlo_stderr']:.4f} ({m['runs']} runs) | "
                    f"{m['ratio']:.3f} |")
        lines.append(row + f" {left} |")
    if mc:
        lines += ["", "± is the standard error of the Monte-Carlo TRMS (from the runs' spread); the",
                  "covariance column the budget's total (the same analysis `insbench run` reports)."]
    lines += ["", "## The gyro biases' part of TRMS^2 [nmi^2], without / with the table", "",
              "| scenario | x | y | z |", "|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['name']} | " + " | ".join(f"{off:.4f} / {on:.4f}" for off, on in
                                                      (r["gyro_bias"][a] for a in "xyz")) + " |")
    return "\n".join(lines) + "\n"


GRAVITY_NOTES = """The field is part of the truth and of the covariance's true errors, never of the
filter's model (`docs/error-model.md`, the gravity field): each deflection acts on the INS
as a horizontal accelerometer error g xi resolved in n (10 arcsec = 48.5 ug, more than the
paper's whole 30 ug accelerometer budget), the anomaly only through the vertical channel
(held here, so it has no share). The fields' parameters and their sources or assumptions
are in the scenario files (`scenarios/gravity/`). "Gyro for the target" is `insbench spec`
on the scenario (gyro bias and angle random walk tied, the same number in deg/h and
deg/sqrt(h), as the paper's section 4): the largest gyro that meets the target over the
scenario's navigation, with every other term as the scenario gives it; where the field and
the accelerometers alone already exceed the target, no gyro does."""


def _gyro(values):
    if isinstance(values, str):
        return "none: " + values.split(" alone give ")[-1].split(",")[0] if " alone give " in values else values
    return f"{values['gyro_bias_dph']:.3g} deg/h"


def gravity_markdown(rows, target_nmi):
    """reports/gravity.md.  rows (``studies.budget.gravity_rows``): per scenario its name, the
    budgets ``on`` (with the field) and ``off`` (without), the field's share of TRMS^2 and
    the gyro for the target with and without the field (``gyro_on``, ``gyro_off``)."""
    lines = ["# The gravity field as an error source: TRMS, its share and the gyro it leaves", "",
             "Made by `insbench budget --gravity` from `scenarios/gravity/`: the covariance analysis",
             "with the field and the same scenario without it (normal gravity the truth).", "",
             GRAVITY_NOTES, "",
             f"| scenario | hours | TRMS without field [nmi] | with field [nmi] | field's share of TRMS^2 "
             f"| gyro for {target_nmi:g} nmi, without field | with field |",
             "|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['name']} | {r['hours']:g} | {r['off']['total_trms_nmi']:.4f} | "
                     f"{r['on']['total_trms_nmi']:.4f} | {100 * r['gravity_share']:.1f} % | "
                     f"{_gyro(r['gyro_off'])} | {_gyro(r['gyro_on'])} |")
    lines += ["", "## What the paper's conclusion becomes", "",
              "The paper sizes the gyro at 0.0011 deg/h (and deg/sqrt(h)) for 1 nmi TRMS in 24 h at 30 ug;",
              "in a field that no model compensates, the deflections take the share above of the error",
              "budget, and the gyro the target leaves is the last column: where it reads \"none\", no",
              "gyro meets the target on that route unless the INS compensates the deflection.", "",
              "## The largest sources with the field", ""]
    for r in rows:
        top = ", ".join(f"{s['name']} {100 * s['share']:.0f} %" for s in r["on"]["sources"][:5])
        lines.append(f"- {r['name']}: {top}")
    return "\n".join(lines) + "\n"


def check_text(report):
    """The verdicts as text: a table per study (phase, statistic, band, value, pass), then
    its diagnostics outside their bands (all of them are in the JSON document)."""
    lines = [f"consistency at alpha = {report['alpha']:g} per study: "
             f"{'PASS' if report['pass'] else 'FAIL'}"]
    for s in report["studies"]:
        lines += ["", f"{s['scenario']} ({s['filter']}, {s['runs']} runs): {'pass' if s['pass'] else 'FAIL'}",
                  f"  {'phase':<12} {'statistic':<22} {'band':>21} {'value':>10}  verdict (runs, power)"]
        lines += [_check_row(t, "pass" if t["pass"] else "FAIL") for t in s["tests"]]
        if any(t.get("power") is not None for t in s["tests"]):
            lines.append(f"  power: each test's chance to fail a filter wrong by {s.get('alternative', 'the stated alternative')}")
        diagnostics = s.get("diagnostics", [])
        outside = [d for d in diagnostics if not d["pass"]]
        if diagnostics:
            lines.append(f"  diagnostics (each at alpha on all {s['runs']} runs, not in the verdict; "
                         f"about alpha of them fall outside by chance): {len(outside)} of "
                         f"{len(diagnostics)} outside")
            lines += [_check_row(d, "outside") for d in outside]
    return "\n".join(lines)


def _check_row(t, word):
    power = "" if t.get("power") is None else f", power {t['power']:.2f}"
    return (f"  {t['phase']:<12} {t['statistic']:<22} [{t['low']:9.4g}, {t['high']:9.4g}] "
            f"{t['value']:10.4g}  {word} ({t['runs']} runs{power})")


def compare_markdown(table, early_s):
    """The filter comparison (``studies.compare``) as a Markdown table (numbers only; what
    they mean is in the docs); early_s: the times into the fine alignment [s] of its
    heading columns."""
    def f(x, spec):
        return "-" if x is None else format(x, spec)
    c = table["covariance"]
    lines = [f"# {table['scenario']}: filters on the same runs", "",
             f"Initial heading offset {table['heading_offset_deg']:g} deg. Attitude errors "
             f"(Monte-Carlo RMS over runs) at {', '.join(f'{t:g} s' for t in early_s)} into the "
             f"fine alignment and at its end; horizontal errors at the end of navigation, north "
             f"and east pooled. The linear ES-KF's closed-loop covariance predicts at the end of "
             f"the alignment {c['alignment_tilt_sigma_deg']:.5f} deg of tilt and "
             f"{c['alignment_heading_sigma_deg']:.4f} deg of heading (1 sigma); its horizontal "
             f"prediction is the covariance column.", "",
             "| filter | runs | " + " | ".join(f"heading at {t:g} s [deg]" for t in early_s) +
             " | tilt at end of alignment [deg] | heading at end of alignment [deg] | horizontal "
             "RMS [m] | filter's sigma [m] | covariance sigma [m] | TRMS [m] | study [s] |",
             "|---|---|" + "---|" * (len(early_s) + 7)]
    for r in table["filters"]:
        early = " | ".join(f(r[f"heading_rms_deg_at_{int(t)}s"], ".3f") for t in early_s)
        lines.append(f"| {r['filter']} | {r['runs']} | {early} | {f(r['alignment_tilt_rms_deg'], '.5f')} | "
                     f"{f(r['alignment_heading_rms_deg'], '.4f')} | {f(r['horizontal_rms_m'], '.3f')} | "
                     f"{f(r['horizontal_filter_sigma_m'], '.3f')} | "
                     f"{f(r['horizontal_covariance_sigma_m'], '.3f')} | {f(r['trms_m'], '.3f')} | "
                     f"{r['seconds']:.1f} |")
    return "\n".join(lines) + "\n"


def verdict_rows(v):
    """The study's verdict (``studies.verdict``) as (label, text) rows: who, the check's
    verdict with each phase's, the headline numbers in their units, the notes.  Drawn by the recording's
    ``verdict`` panel (``verdict_markdown``) and printed by ``insbench run``."""
    def m(x):
        return "-" if x is None else f"{x:.2f} m"

    def nmi(x):
        return "-" if x is None else f"{x:.4f} nmi"
    rows = [("scenario", v["scenario"]), ("filter", f"{filter_text(v['filter'])}, {v['navigation']}"),
            ("runs", f"{v['runs']} (seed {v['seed']})")]
    if "check" in v:  # the verdict itself first, its phases on one line
        c = v["check"]
        phases = ", ".join(p["phase"] + (" pass" if p["pass"] else f" FAIL ({', '.join(p['failed'])})")
                           for p in c["phases"])
        rows.append(("consistency (check)", f"{'PASS' if c['pass'] else 'FAIL'} at alpha = "
                                            f"{c['alpha']:g}: {phases}"))
    else:
        rows.append(("consistency", "not judged (insbench check judges it)"))
    for h in v["headline"]:
        if h["unit"] == "nmi":
            se = "" if h["monte_carlo_stderr"] is None else f" +- {h['monte_carlo_stderr']:.4f} (s.e.)"
            rows.append((h["quantity"], f"covariance {nmi(h['covariance'])}, Monte-Carlo "
                         f"{nmi(h['monte_carlo'])}{se}" + ("" if h["index"] is None else
                                                          f", index eq48+eq58 {nmi(h['index'])}")))
        else:
            at = (f" at {h['t_h']:.2f} h (outage {h['outage_h'][0]:.2f}-{h['outage_h'][1]:.2f} h)"
                  if "outage_h" in h else "")
            rows.append((h["quantity"], f"Monte-Carlo RMS {m(h['monte_carlo_rms_m'])}{at}; filter's "
                         f"sigma {m(h['filter_sigma_m'])}, covariance's {m(h['covariance_sigma_m'])}"))
    rows += [("note", n) for n in v["notes"]]
    return rows


#: how a filter's linearisation reads (``studies.verdict.filter_description``)
LINEARISATION_TEXT = {"estimate": "model at its own estimate", "truth": "model along the truth"}


def filter_text(f):
    """A verdict's filter in words: "eskf (model at its own estimate)"; f its dict
    {"type", "linearisation"} (or a name alone, as verdicts written before it said)."""
    if isinstance(f, str):
        return f
    how = LINEARISATION_TEXT.get(f.get("linearisation"))
    return f["type"] if how is None else f"{f['type']} ({how})"


def verdict_markdown(v):
    """The verdict as the recording's Markdown panel: the scenario as its heading, then the
    other ``verdict_rows`` as a list (a narrow panel wraps a list item; it cuts a table's
    cells)."""
    lines = [f"# verdict: {v['scenario']}", ""]
    lines += [f"- **{a}**: {b}" for a, b in verdict_rows(v)[1:]]
    return "\n".join(lines)
