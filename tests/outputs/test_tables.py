"""Table 4's Markdown: what ``insbench table4`` prints is table4.md's table, without its figures."""

from insbench.outputs import tables
from insbench.studies import table4


def _rows():
    rows = []
    for row in range(1, 8):
        for which, paper in (("section4", 0.9 + row / 10), ("all", 1.2 + row / 10)):
            cov = paper * (1 + row / 1000)
            rows.append({"row": row, "errors": which, "paper_nmi": paper, "covariance_nmi": cov,
                         "monte_carlo_nmi": None if row == 3 else cov * 1.01,
                         "monte_carlo_stderr_nmi": None if row == 3 else 0.02,
                         "runs": 0 if row == 3 else 16, "covariance_vs_paper": cov / paper - 1,
                         "scenario": f"row{row}"})
    return rows


def test_the_printed_table_is_the_reports_table(tmp_path):
    rows = _rows()
    values = {k: {"printed": 0.5, "index": 0.6, "covariance": 0.61}
              for k in ("fig2_eq51.png", "fig3_eq48.png", "fig4_eq58.png")}
    text = tables.write_table4(rows, table4.summary_rows(rows), tmp_path, values)
    assert "\n## Figures" in text and (tmp_path / "table4.md").read_text() == text
    assert table4.printed_table(rows) == text.split("\n## Figures")[0].rstrip()
    assert "| 3 | section4 |" in table4.printed_table(rows) and "| RMS | all |" in table4.printed_table(rows)
