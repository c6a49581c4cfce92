"""The covariance analysis with the IMU on a turntable, timed against the same scenario
without it.

    python benchmarks/bench_turntable.py

Measured side by side in one run (``study.covariance_trms``, 24 h of Table 4 row 1 after
its 1 h alignment, 10 s steps):

* ``still_s``: the scenario without the table (the baseline): a stationary IMU's kinematics
  repeat, so most steps share one discretisation (``Kinematics.distinct``);
* ``continuous_s``, ``dual_16pos_s``: ``scenarios/rotation/row1_continuous.yaml`` and
  ``row1_dual_16pos.yaml``: every step's kinematics differ, so every step has its own.
The truth and the Monte-Carlo on a table are not implemented yet (issue 17); their
benchmark (within 20 % of the still truth) comes with them.
"""

from _common import emit, timed

from insbench import scenario  # noqa: E402
from insbench.runs import study, table4  # noqa: E402


def main():
    rot = table4.SCENARIO_DIR / "rotation"
    cont = scenario.load(rot / "row1_continuous.yaml")
    dual = scenario.load(rot / "row1_dual_16pos.yaml")
    still = cont.model_copy(update={"turntable": None})
    timed(study.covariance_trms, still)  # warm the compiled kernels
    _, t_still = timed(study.covariance_trms, still)
    _, t_cont = timed(study.covariance_trms, cont)
    _, t_dual = timed(study.covariance_trms, dual)
    fig = dict(still_s=round(t_still, 2), continuous_s=round(t_cont, 2), dual_16pos_s=round(t_dual, 2),
               continuous_ratio=round(t_cont / t_still, 2), dual_ratio=round(t_dual / t_still, 2))
    print(f"covariance of row 1, 24 h: still {t_still:.2f} s; continuous rotation {t_cont:.2f} s "
          f"({t_cont / t_still:.2f} x); 16-position dual axis {t_dual:.2f} s ({t_dual / t_still:.2f} x)")
    emit(fig)


if __name__ == "__main__":
    main()
