"""Truth + exact-IMU generation, and the whole noisy pipeline for a batch, with peak memory.

    python benchmarks/bench_pipeline.py [--runs 64] [--hours 24]

The batch consumer keeps only a running sum of the squared radial error per epoch
(what a TRMS needs), so memory is what the pipeline itself holds.
"""


from _common import batch_args, emit, peak_rss_mb, timed

import numpy as np  # noqa: E402

from insbench import imu_model, pipeline  # noqa: E402
from insbench.imu import TruthStream  # noqa: E402
from insbench.motions import table4_motions  # noqa: E402
from insbench.trajectory import Trajectory  # noqa: E402

DT = 0.01


def main():
    args, n = batch_args(dt=DT)
    traj = Trajectory(table4_motions()["10kn_360deg_per_24h"])

    # truth + exact IMU generation (warm: compile on a short call first)
    TruthStream(traj, DT).next(100)
    s = TruthStream(traj, DT, out_every=100)
    _, t_gen = timed(lambda: [s.next(min(360000, n - k)) for k in range(0, n, 360000)])

    # the whole noisy pipeline: biases, ARW and VRW on 6 axes, generated inside the kernel
    spec = imu_model.ImuSpec.from_field_units(gyro_bias_dph=0.0011, arw_dpsh=0.0011,
                                              accel_bias_ug=30, vrw_ug_rthz=10)
    rngs = [np.random.default_rng(q) for q in np.random.SeedSequence(2024).spawn(args.runs)]
    batch = pipeline.Batch(traj, imu_model.draw(spec, rngs), rngs, DT, out_every=100)
    sq = []

    def consume():
        for c in pipeline.stream(batch, n * DT, chunk_s=600.0, workers=2):
            e = pipeline.nav_errors(c.truth, c.nav)
            sq.append(np.sum(e["radial"] ** 2, axis=0))

    _, t_pipe = timed(consume)
    trms = float(np.sqrt(np.mean(np.concatenate(sq)) / args.runs))
    fig = dict(
        samples=n, runs=args.runs, hours=args.hours,
        generation_samples_per_s=n / t_gen,
        pipeline_samples_per_s=args.runs * n / t_pipe,
        pipeline_wall_s=round(t_pipe, 2),
        peak_rss_mb=round(peak_rss_mb(), 1),
        trms_m=trms,
    )
    print(f"truth + exact IMU : {fig['generation_samples_per_s']:.3g} samples/s (10 kn, 360 deg/24 h)")
    print(f"noisy pipeline    : {fig['pipeline_samples_per_s']:.3g} samples/s, {args.runs} runs on 2 cores")
    print(f"peak RSS          : {fig['peak_rss_mb']:.0f} MB")
    print(f"TRMS ({args.hours:g} h)      : {trms:.0f} m (biases + ARW + VRW, from truth, no alignment)")
    emit(fig)


if __name__ == "__main__":
    main()
