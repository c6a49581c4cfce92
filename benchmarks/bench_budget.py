"""The error budget and the spec solver, timed against the covariance runs they replace.

    python benchmarks/bench_budget.py

Measured side by side in one run:

* ``table4_cov_s``: ``insbench table4 --runs 0`` (14 covariance runs, the table, the
  figures) — the baseline; ``table4_budget_s``: the budget of every row and both error sets,
  every source (``studies.budget.table4_budgets``); target budget <= 2 x baseline.  The budget
  is one pass per scenario, not one per source: the constant sources (biases, scale factors,
  misalignments, initial errors) ride as columns of one n x C matrix, only the white-noise
  sources are carried as covariances (``estimation.budget``).
* ``cov_row1_s``: one covariance run of row 1 (``study.covariance_trms``); ``spec_row1_s``:
  the spec solve on it (gyro bias = ARW for 1 nmi in 24 h, ``studies.spec.solve``); target
  spec <= 5 x one covariance run.
"""

import sys
import tempfile

from _common import emit, timed

from insbench import scenario, units as u  # noqa: E402
from insbench.studies import budget, spec, study, table4  # noqa: E402


def main():
    timed(study.covariance_trms, scenario.load(table4.SCENARIO_DIR / "table4/row1_stationary.yaml"))  # warm
    _, t_cov = timed(table4.table4, runs=0, out=tempfile.mkdtemp(), reports=tempfile.mkdtemp(),
                     progress=False)
    _, t_budget = timed(budget.table4_budgets)
    sc = scenario.load(table4.SCENARIO_DIR / "table4/row1_stationary.yaml")
    _, t_one = timed(study.covariance_trms, sc)
    res, t_spec = timed(spec.solve, sc, u.NMI, 24.0, ["gyro_bias_dph", "arw_dpsh"])
    fig = dict(table4_cov_s=round(t_cov, 2), table4_budget_s=round(t_budget, 2),
               budget_ratio=round(t_budget / t_cov, 3), cov_row1_s=round(t_one, 3),
               spec_row1_s=round(t_spec, 3), spec_ratio=round(t_spec / t_one, 3),
               spec_covariance_runs=res["runs"])
    print(f"table4 --runs 0: {t_cov:.1f} s; the budget of all 14 scenarios, every source: "
          f"{t_budget:.1f} s ({t_budget / t_cov:.2f} x, target <= 2)")
    print(f"row 1: one covariance run {t_one:.2f} s; spec solve {t_spec:.2f} s "
          f"({t_spec / t_one:.2f} x, target <= 5; {res['runs']} covariance runs)")
    emit(fig)


if __name__ == "__main__":
    sys.exit(main())
