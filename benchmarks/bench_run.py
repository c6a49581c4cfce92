"""One hour of alignment (coarse + fine filter) then 24 h free inertial at 100 Hz.

    python benchmarks/bench_run.py [--runs 16] [--hours 24]

One run and a batch (default 16) on the machine's cores, the paper's section-4 errors,
stationary (Table 4 row 1).  Baseline in the same run: the covariance analysis of the
same phases (what the Monte-Carlo is checked against).  Wall seconds, and the
samples/s of the whole run (alignment included).
"""

import argparse

from _common import emit, timed

import numpy as np  # noqa: E402

from insbench.analysis import metrics  # noqa: E402
from insbench.estimation import alignment  # noqa: E402
from insbench.runs import run  # noqa: E402
from insbench.sensors import imu_errors  # noqa: E402
from insbench.sensors.imu_errors import ImuSpec  # noqa: E402
from insbench.timing import Timing  # noqa: E402
from insbench.truth.motions import after_alignment, table4_motions  # noqa: E402
from insbench.truth.trajectory import Trajectory  # noqa: E402

SPEC = ImuSpec.from_field_units(gyro_bias_dph=0.0011, arw_dpsh=0.0011, accel_bias_ug=30)
DT = 0.01


def batch(traj, config, runs, hours, seed=1):
    ss = np.random.SeedSequence(seed).spawn(runs)
    imu = [np.random.default_rng(s.spawn(2)[0]) for s in ss]
    aid = [np.random.default_rng(s.spawn(2)[1]) for s in ss]
    return run.align_and_navigate(traj, SPEC, imu_errors.draw(SPEC, imu), imu, aid, config,
                                  Timing.for_alignment(config, DT, 1.0, hours * 3600.0))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=16)
    ap.add_argument("--hours", type=float, default=24.0)
    args = ap.parse_args()
    config = alignment.AlignmentConfig()
    traj = Trajectory(after_alignment(table4_motions()["stationary"], config.duration))
    batch(traj, config, 2, 0.1)  # compile
    samples = (config.duration + args.hours * 3600.0) / DT
    res1, t1 = timed(batch, traj, config, 1, args.hours)
    resb, tb = timed(batch, traj, config, args.runs, args.hours)
    (cres, _), tc = timed(run.covariance_run, traj, SPEC, config, args.hours * 3600.0, 10.0)
    e = resb.errors()
    fig = dict(
        runs=args.runs, hours=args.hours, align_h=config.duration / 3600.0,
        one_run_wall_s=round(t1, 2), batch_wall_s=round(tb, 2),
        one_run_samples_per_s=samples / t1, batch_samples_per_s=args.runs * samples / tb,
        covariance_wall_s=round(tc, 2),
        batch_trms_nmi=metrics.ensemble_trms(e["north"], e["east"]) / 1852.0,
        covariance_trms_nmi=float(metrics.covariance_trms_curve(
            cres.P_ne[:, 0, 0], cres.P_ne[:, 1, 1])[-1] / 1852.0),
    )
    print(f"1 h alignment + {args.hours:g} h navigation at 100 Hz")
    print(f"  one run        : {t1:6.2f} s ({fig['one_run_samples_per_s']:.3g} samples/s)")
    print(f"  {args.runs:3d} runs       : {tb:6.2f} s ({fig['batch_samples_per_s']:.3g} samples/s)")
    print(f"  covariance     : {tc:6.2f} s (same phases, 10 s steps)")
    print(f"  TRMS           : {fig['batch_trms_nmi']:.3f} nmi ({args.runs} runs), "
          f"{fig['covariance_trms_nmi']:.3f} nmi (covariance)")
    emit(fig)


if __name__ == "__main__":
    main()
