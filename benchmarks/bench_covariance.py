"""24 h covariance analysis with every error state of an "all errors" spec, at 10 s and 1 s steps.

    python benchmarks/bench_covariance.py [--hours 24]

39 states: 9 navigation + gyro and accelerometer bias, Gauss-Markov, scale factor
and six misalignments.  Stationary (the target: <= 2 s at 1 s steps) and a moving
profile (10 kn, 360 deg/24 h: F changes every step, one exponential per step).
Baseline measured in the same run: the textbook loop (full 2n x 2n Van Loan with
scipy per step, numpy P update) on one hour, scaled to the same span.
"""

import argparse

from _common import cold_numba_cache, emit, timed

cold_numba_cache()

import numpy as np  # noqa: E402
import scipy.linalg  # noqa: E402

from insbench.estimation import covariance, errormodel  # noqa: E402
from insbench.sensors.imu_errors import ImuSpec  # noqa: E402
from insbench.truth.motions import table4_motions  # noqa: E402
from insbench.truth.trajectory import Trajectory  # noqa: E402

SPEC = ImuSpec.from_field_units(
    gyro_bias_dph=0.0011, arw_dpsh=0.0011, gyro_gm_dph=0.0005, gyro_gm_tau_s=3600,
    gyro_sf_ppm=5, gyro_misalignment_arcsec=3, accel_bias_ug=30, vrw_ug_rthz=10,
    accel_gm_ug=5, accel_gm_tau_s=3600, accel_sf_ppm=50, accel_misalignment_arcsec=10)


def naive(traj, duration, step):
    """Per step: F and Q, a 2n x 2n expm, P update, all in plain numpy/scipy."""
    layout = errormodel.StateLayout.from_spec(SPEC)
    P = covariance.initial_covariance(layout, SPEC)
    n_steps = int(duration / step)
    kin = errormodel.KinematicsStream(traj, step).next(n_steps)
    n = layout.n
    for k in range(n_steps):
        one = kin.take([k])
        F = errormodel.system_matrices(layout, one, SPEC)[0]
        Q = errormodel.process_noise(layout, one, SPEC)[0]
        M = np.zeros((2 * n, 2 * n))
        M[:n, :n], M[:n, n:], M[n:, n:] = -F, Q, F.T
        E = scipy.linalg.expm(M * step)
        Phi = E[n:, n:].T
        P = Phi @ P @ Phi.T + Phi @ E[:n, n:]
    return P


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--hours", type=float, default=24.0)
    args = ap.parse_args()
    duration = args.hours * 3600.0
    motions = table4_motions()
    fig = {"states": errormodel.StateLayout.from_spec(SPEC).n, "hours": args.hours}
    st = Trajectory(motions["stationary"])
    _, fig["compile_and_first_call_s"] = timed(covariance.analyse, st, SPEC, 3600.0, 60.0)
    for name in ("stationary", "10kn_360deg_per_24h"):
        traj = Trajectory(motions[name])
        for step in (10.0, 1.0):
            res, wall = timed(covariance.analyse, traj, SPEC, duration, step)
            key = f"{'stationary' if name == 'stationary' else 'moving'}_{int(step)}s"
            fig[f"{key}_wall_s"] = round(wall, 3)
            fig[f"{key}_trms_m"] = float(np.sqrt(np.mean(res.horizontal_ms[1:])))
            print(f"{name:22s} step {step:4.0f} s : {wall:6.2f} s for {args.hours:g} h, "
                  f"TRMS {fig[key + '_trms_m']:.1f} m")
    _, t_naive = timed(naive, Trajectory(motions["10kn_360deg_per_24h"]), 3600.0, 1.0)
    fig["naive_1s_wall_s_scaled"] = round(t_naive * duration / 3600.0, 1)
    print(f"baseline (textbook loop, 1 s steps, timed on 1 h): {fig['naive_1s_wall_s_scaled']:.1f} s "
          f"for {args.hours:g} h")
    print(f"compile + first 1 h call: {fig['compile_and_first_call_s']:.2f} s")
    emit(fig)


if __name__ == "__main__":
    main()
