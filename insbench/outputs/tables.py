"""Tables: Table 4 as CSV and Markdown beside the paper; they format what they are handed."""

from pathlib import Path

import pandas as pd

from insbench.atomic import write_atomic


def write_table4(rows, summary, reports="reports", figures=None):
    """reports/table4.csv and reports/table4.md, side by side with the paper.

    rows: one dict per row and error set (``studies.table4.table4_report``); summary: the RMS
    over the rows per error set (``studies.table4.summary_rows``); ``figures``: the 24 h values
    of Figs 2-4 (file name -> covariance, index, printed [nmi]), to report where the
    paper's printed equations change a number.  Returns the Markdown text."""
    rep = Path(reports)
    rep.mkdir(parents=True, exist_ok=True)
    df = pd.DataFrame(rows)
    write_atomic(rep / "table4.csv", lambda p: df.to_csv(p, index=False))
    lines = table4_lines(rows, summary)
    if figures:
        lines += figure_lines(figures)
    text = "\n".join(lines) + "\n"
    write_atomic(rep / "table4.md", lambda p: p.write_text(text))
    return text


def table4_lines(rows, summary):
    """The lines of Table 4 beside the paper (what ``insbench table4`` prints): the rows, the
    RMS per error set and the note on the readings of the paper."""
    lines = ["# Table 4 reproduced: 24 h TRMS (nmi), 36 deg N, 1 h alignment at heading 0", "",
             "Regenerate: `insbench table4 --runs N --reports reports` (or `insbench report --reports reports` from existing results).", "",
             "| row | errors | paper | covariance | cov / paper - 1 | Monte-Carlo | MC s.e. | runs |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        mc = "-" if r["monte_carlo_nmi"] is None else f"{r['monte_carlo_nmi']:.3f}"
        se = "-" if r["monte_carlo_stderr_nmi"] is None else f"{r['monte_carlo_stderr_nmi']:.3f}"
        lines.append(f"| {r['row']} | {r['errors']} | {r['paper_nmi']:.2f} | "
                     f"{r['covariance_nmi']:.3f} | {100 * r['covariance_vs_paper']:+.1f} % | "
                     f"{mc} | {se} | {r['runs']} |")
    for s in summary:
        p, c = s["paper_nmi"], s["covariance_nmi"]
        mc = "-" if s["monte_carlo_nmi"] is None else f"{s['monte_carlo_nmi']:.3f}"
        lines.append(f"| RMS | {s['errors']} | {p:.2f} | {c:.3f} | {100 * (c / p - 1):+.1f} % | "
                     f"{mc} | | |")
    lines += ["", "Readings of the paper's wording (turn rates, the sense of rotation of rows 4 and 6, "
              "the swing wave, the alignment aiding) are stated in each scenario file "
              "(`scenarios/table4/`); the all-errors scale factors and misalignments are cited there."]
    return lines


def figure_lines(figures):
    """The lines of table4.md after the table: the figures and where the paper's misprints
    change a number (``figures``: the 24 h values of Figs 2-4)."""
    f2, f3, f4 = (figures[k] for k in ("fig2_eq51.png", "fig3_eq48.png", "fig4_eq58.png"))
    return ["", "## Figures", "",
            "![Fig 2](fig2_eq51.png) ![Fig 3](fig3_eq48.png) ![Fig 4](fig4_eq58.png)", "",
            "![Fig 5](fig5_spec_24h.png)", "",
            " ".join(f"![row {r}](table4_row{r}.png)" for r in range(1, 8)), "",
            "Each row figure (section-4 errors): the radial error, as the covariance's RMS and "
            "95 % radial bound (the 2-D Gaussian's, not a multiple of the RMS) and the runs' "
            "RMS and 95th percentile; below, the TRMS over [0, t] of both, with the paper's value.", "",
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
