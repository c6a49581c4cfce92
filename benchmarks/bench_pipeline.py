"""Truth + exact-IMU generation, and the whole noisy pipeline for a batch, with peak memory.

    python benchmarks/bench_pipeline.py [--runs 64] [--hours 24]

The batch consumer keeps only a running sum of the squared radial error per epoch
(what a TRMS needs), so memory is what the pipeline itself holds.
"""


from _common import batch_args, emit, peak_rss_mb, timed

import numpy as np  # noqa: E402

from insbench.ins import pipeline  # noqa: E402
from insbench.sensors import imu_errors  # noqa: E402
from insbench.truth.ideal_imu import TruthStream  # noqa: E402
from insbench.truth.motions import table4_motions  # noqa: E402
from insbench.truth.trajectory import Trajectory  # noqa: E402

DT = 0.01


def generation_rate(traj, n, repeats=3):
    """Median samples/s of truth + exact IMU generation over n samples, chunks discarded as
    a streaming consumer does (keeping them all would time page faults, not the kernel)."""
    TruthStream(traj, DT).next(100)  # compile outside the timing

    def stream_all():
        s = TruthStream(traj, DT, out_every=100)
        for k in range(0, n, 360000):
            s.next(min(360000, n - k))  # each chunk dropped before the next is made

    return float(np.median([n / timed(stream_all)[1] for _ in range(repeats)]))


def main():
    args, n = batch_args(dt=DT)
    motions = table4_motions()
    traj = Trajectory(motions["10kn_360deg_per_24h"])
    gen = generation_rate(traj, n)
    gen_sea = generation_rate(Trajectory(motions["10kn_sea_state"]), min(n, 360000 * 4))

    # baseline: numpy's generator filling the 6 noise axes of one run, in bulk
    buf = np.empty((360000, 6))
    rng = np.random.default_rng(0)
    _, t_fill = timed(lambda: [rng.standard_normal(out=buf) for _ in range(5)])

    # the whole noisy pipeline: biases, ARW and VRW on 6 axes, generated inside the kernel
    spec = imu_errors.ImuSpec.from_field_units(gyro_bias_dph=0.0011, arw_dpsh=0.0011,
                                              accel_bias_ug=30, vrw_ug_rthz=10)
    rngs = [np.random.default_rng(q) for q in np.random.SeedSequence(2024).spawn(args.runs)]
    g = [np.random.default_rng(1)]  # its own generator: the timed runs' streams stay untouched
    list(pipeline.stream(pipeline.Batch(traj, imu_errors.draw(spec, g), g, DT, 100), 100 * DT,
                         workers=1))  # compile outside the timing
    batch = pipeline.Batch(traj, imu_errors.draw(spec, rngs), rngs, DT, out_every=100)
    sq = []

    def consume():
        for c in pipeline.stream(batch, n * DT, chunk_s=600.0, workers=2):
            e = pipeline.nav_errors(c.truth, c.nav)
            sq.append(np.sum(e["radial"] ** 2, axis=0))

    _, t_pipe = timed(consume)
    trms = float(np.sqrt(np.mean(np.concatenate(sq)) / args.runs))
    fig = dict(
        samples=n, runs=args.runs, hours=args.hours,
        generation_samples_per_s=gen,
        generation_sea_state_samples_per_s=gen_sea,
        pipeline_samples_per_s=args.runs * n / t_pipe,
        pipeline_wall_s=round(t_pipe, 2),
        numpy_normal_fill_6axes_samples_per_s=5 * buf.shape[0] / t_fill,
        peak_rss_mb=round(peak_rss_mb(), 1),
        trms_m=trms,
    )
    print(f"truth + exact IMU : {gen:.3g} samples/s (10 kn, 360 deg/24 h; median of 3)")
    print(f"  with sea state  : {gen_sea:.3g} samples/s (roll, pitch, heave sinusoids)")
    print(f"noisy pipeline    : {fig['pipeline_samples_per_s']:.3g} samples/s, {args.runs} runs on 2 cores")
    print(f"baseline          : numpy fills 6 noise axes at "
          f"{fig['numpy_normal_fill_6axes_samples_per_s']:.3g} samples/s on 1 core")
    print(f"peak RSS          : {fig['peak_rss_mb']:.0f} MB")
    print(f"TRMS ({args.hours:g} h)      : {trms:.0f} m (biases + ARW + VRW, from truth, no alignment)")
    emit(fig)


if __name__ == "__main__":
    main()
