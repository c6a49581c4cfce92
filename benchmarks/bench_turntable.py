"""The IMU on a turntable, timed against the same ship motion without it, in one run:
the truth's exact IMU increments, the noisy pipeline (truth, corruption, strapdown) and the
covariance analysis.

    python benchmarks/bench_turntable.py [--runs 16] [--hours 6]

Truth + exact IMU (samples/s, median of 3, the 10 kn sea-state motion of Table 4's
``10kn_sea_state``, chunks dropped as a streaming consumer does) and the noisy pipeline
(``--runs`` runs of ``--hours`` with biases, ARW and VRW on 2 cores): ``still`` (the
baseline), ``continuous`` (6 deg/s) and ``dual_16pos`` (the 16-position sequence, 300 s
dwells, 10 deg/s slews), all with 10 deg/s^2 ramps.

The covariance analysis (``study.covariance_trms``, 24 h of Table 4 row 1 after
its 1 h alignment, 10 s steps):

* ``still_s``: the scenario without the table (the baseline): a stationary IMU's kinematics
  repeat, so most steps share one discretisation (``Kinematics.distinct``);
* ``continuous_s``, ``dual_16pos_s``: ``scenarios/rotation/row1_continuous.yaml`` and
  ``row1_dual_16pos.yaml``: every step's kinematics differ, so every step has its own.
"""

import math

from _common import batch_args, emit, timed

import numpy as np  # noqa: E402

from insbench import scenario  # noqa: E402
from insbench.ins import pipeline  # noqa: E402
from insbench.studies import study, table4  # noqa: E402
from insbench.sensors import imu_errors  # noqa: E402
from insbench.truth import turntable  # noqa: E402
from insbench.truth.ideal_imu import TruthStream  # noqa: E402
from insbench.truth.motions import table4_motions  # noqa: E402
from insbench.truth.trajectory import Trajectory  # noqa: E402

DT = 0.01
DEG = math.pi / 180.0
TABLES = {
    "still": None,
    "continuous": turntable.continuous(6 * DEG, 10 * DEG).starting_at(300.0),
    "dual_16pos": turntable.indexed(turntable.dual_axis_positions(16), 300.0, 10 * DEG,
                                    10 * DEG).starting_at(300.0),
}


def generation_rate(traj, n, table, repeats=3):
    """Median samples/s of the truth's increments over n samples (chunks dropped)."""
    TruthStream(traj, DT, table=table).next(100)  # compile outside the timing

    def stream_all():
        s = TruthStream(traj, DT, out_every=100, table=table)
        for k in range(0, n, 360000):
            s.next(min(360000, n - k))

    return float(np.median([n / timed(stream_all)[1] for _ in range(repeats)]))


def pipeline_rate(traj, n, runs, table):
    """samples/s of the noisy pipeline (runs x n samples, 2 cores)."""
    spec = imu_errors.ImuSpec.from_field_units(gyro_bias_dph=0.0011, arw_dpsh=0.0011,
                                              accel_bias_ug=30, vrw_ug_rthz=10)
    rngs = [np.random.default_rng(q) for q in np.random.SeedSequence(2024).spawn(runs)]
    g = [np.random.default_rng(1)]
    list(pipeline.stream(pipeline.Batch(traj, imu_errors.draw(spec, g), g, DT, 100, table=table),
                         100 * DT, workers=1))  # compile outside the timing
    batch = pipeline.Batch(traj, imu_errors.draw(spec, rngs), rngs, DT, out_every=100, table=table)

    def consume():
        for c in pipeline.stream(batch, n * DT, chunk_s=600.0, workers=2):
            pipeline.nav_errors(c.truth, c.nav, table)

    return runs * n / timed(consume)[1]


def main():
    args, n = batch_args(runs=16, hours=6.0, dt=DT)
    traj = Trajectory(table4_motions()["10kn_sea_state"])
    gen = {k: generation_rate(traj, n, t) for k, t in TABLES.items()}
    pipe = {k: pipeline_rate(traj, n, args.runs, t) for k, t in TABLES.items()}
    for k in TABLES:
        print(f"{k:11s}: truth + exact IMU {gen[k]:.3g} samples/s ({gen[k] / gen['still']:.2f} x still); "
              f"noisy pipeline {pipe[k]:.3g} samples/s, {args.runs} runs on 2 cores "
              f"({pipe[k] / pipe['still']:.2f} x still)")
    rot = table4.SCENARIO_DIR / "rotation"
    cont = scenario.load(rot / "row1_continuous.yaml")
    dual = scenario.load(rot / "row1_dual_16pos.yaml")
    still = cont.model_copy(update={"turntable": None})
    timed(study.covariance_trms, still)  # warm the compiled kernels
    _, t_still = timed(study.covariance_trms, still)
    _, t_cont = timed(study.covariance_trms, cont)
    _, t_dual = timed(study.covariance_trms, dual)
    fig = dict(still_s=round(t_still, 2), continuous_s=round(t_cont, 2), dual_16pos_s=round(t_dual, 2),
               continuous_ratio=round(t_cont / t_still, 2), dual_ratio=round(t_dual / t_still, 2),
               generation_samples_per_s=gen, pipeline_samples_per_s=pipe, runs=args.runs,
               hours=args.hours)
    print(f"covariance of row 1, 24 h: still {t_still:.2f} s; continuous rotation {t_cont:.2f} s "
          f"({t_cont / t_still:.2f} x); 16-position dual axis {t_dual:.2f} s ({t_dual / t_still:.2f} x)")
    emit(fig)


if __name__ == "__main__":
    main()
