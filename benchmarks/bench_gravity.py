"""The gravity field's cost, timed against the same runs without it, in one run: the noisy
pipeline (truth, the field's increments, corruption, strapdown) and the covariance analysis.

    python benchmarks/bench_gravity.py [--runs 16] [--hours 6]

The pipeline: ``--runs`` runs of ``--hours`` of Table 4 row 4's motion (10 kn, turning) at
100 Hz with biases, ARW and VRW on 2 cores, ``none`` (the baseline) and ``field`` (a
third-order Gauss-Markov field, 10 arcsec, 25 mGal, 40 km: each run's field drawn along the
track, the IMU's attitude at every sample, -C^T delta_g dt added).  The covariance analysis:
``scenarios/gravity/row4_open_ocean.yaml`` (24 h after the 1 h alignment, 10 s steps) and the
same scenario without its field.
"""

from _common import batch_args, emit, timed

import numpy as np  # noqa: E402

from insbench import scenario  # noqa: E402
from insbench.ins import pipeline  # noqa: E402
from insbench.sensors import imu_errors  # noqa: E402
from insbench.studies import study, table4  # noqa: E402
from insbench.truth import gravity  # noqa: E402

DT = 0.01


def pipeline_rate(traj, n, runs, field):
    """samples/s of the noisy pipeline (runs x n samples, 2 cores), with ``field`` or none."""
    spec = imu_errors.ImuSpec.from_field_units(gyro_bias_dph=0.0011, arw_dpsh=0.0011,
                                              accel_bias_ug=30, vrw_ug_rthz=10)

    def batch(k):
        rngs = [np.random.default_rng(q) for q in np.random.SeedSequence(2024).spawn(k)]
        along = None if field is None else gravity.AlongTrack(
            field, traj, n * DT, [np.random.default_rng(q) for q in np.random.SeedSequence(7).spawn(k)])
        return pipeline.Batch(traj, imu_errors.draw(spec, rngs), rngs, DT, 100, gravity=along)
    list(pipeline.stream(batch(1), 100 * DT, workers=1))  # compile outside the timing
    b = batch(runs)

    def consume():
        for c in pipeline.stream(b, n * DT, chunk_s=600.0, workers=2):
            pipeline.nav_errors(c.truth, c.nav)

    return runs * n / timed(consume)[1]


def main():
    args, n = batch_args(runs=16, hours=6.0, dt=DT)
    with_field = scenario.load(table4.SCENARIO_DIR / "gravity" / "row4_open_ocean.yaml")
    without = with_field.model_copy(update={"gravity": None})
    traj = with_field.trajectory()
    field = with_field.imu_spec().gravity
    pipe = {"none": pipeline_rate(traj, n, args.runs, None),
            "field": pipeline_rate(traj, n, args.runs, field)}
    for k, v in pipe.items():
        print(f"{k:6s}: noisy pipeline {v:.3g} samples/s, {args.runs} runs of {args.hours:g} h on 2 cores "
              f"({v / pipe['none']:.2f} x none)")
    timed(study.covariance_trms, without)  # warm the compiled kernels
    _, t_none = timed(study.covariance_trms, without)
    _, t_field = timed(study.covariance_trms, with_field)
    print(f"covariance of row 4 in the open-ocean field, 24 h: without the field {t_none:.2f} s; "
          f"with it {t_field:.2f} s ({t_field / t_none:.2f} x)")
    emit(dict(pipeline_samples_per_s=pipe, pipeline_ratio=round(pipe["field"] / pipe["none"], 3),
              covariance_none_s=round(t_none, 2), covariance_field_s=round(t_field, 2),
              covariance_ratio=round(t_field / t_none, 2), runs=args.runs, hours=args.hours))


if __name__ == "__main__":
    main()
