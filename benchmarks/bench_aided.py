"""GNSS-aided navigation with the ES-KF driven through the filter interface, timed.

    python benchmarks/bench_aided.py [--hours 24] [--mc-runs 4]

One run: 1 h alignment underway + 24 h (``--hours``; ``run_24h_s`` only at 24) at 100 Hz, GNSS position at 1 Hz, the ES-KF with
15 states (navigation, gyro and accelerometer biases), 10 kn on 040 deg.  Baseline in the
same run: the same run free-inertial (the IMU integration alone, no filter after the
alignment).  ``mc_s``: ``insbench run``'s Monte-Carlo of ``scenarios/aided/
gnss_24h_outage_1h_at_6h.yaml`` with ``--mc-runs`` runs on the machine's cores (worker
processes), and ``mc100_s`` that figure scaled to 100 runs (runs are independent: linear).
``plugin_overhead``: the time the bench spends around a Python filter (measurement models,
stacking, feedback; the IMU integration of the baseline taken off) as a fraction of the
time inside the filter's own methods.  ``pyins_run_24h_s`` is null: the pyins adapter is
not written yet (see the issue's note).
"""

import os
from pathlib import Path
import tempfile
import time

from _common import emit, timed

import numpy as np  # noqa: E402

from insbench import scenario, units as u  # noqa: E402
from insbench.estimation import alignment, filters, measurements  # noqa: E402
from insbench.runs import montecarlo, run  # noqa: E402
from insbench.sensors import aids, imu_errors  # noqa: E402
from insbench.sensors.imu_errors import ImuSpec  # noqa: E402
from insbench.timing import Timing  # noqa: E402
from insbench.truth.motions import after_alignment  # noqa: E402
from insbench.truth.trajectory import MotionProfile, Trajectory  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
SPEC = ImuSpec.from_field_units(gyro_bias_dph=0.0011, arw_dpsh=0.0011, accel_bias_ug=30)
CONFIG = alignment.AlignmentConfig(duration=3600.0, coarse=600.0, method="inertial",
                                   velocity_sigma=0.05, filter_states=("b_g", "b_a"))
GNSS = aids.GnssSpec(rate_hz=1.0, sigma_white=(1.5, 1.5, 3.0), lever_arm=(20.0, 0.0, -25.0))


class Timed(filters.ErrorStateKF):
    """The ES-KF with the time spent inside its own methods counted."""
    spent = 0.0

    def predict(self, Phi, Qd):
        t0 = time.perf_counter()
        super().predict(Phi, Qd)
        Timed.spent += time.perf_counter() - t0

    def update(self, z, H, R):
        t0 = time.perf_counter()
        nu = super().update(z, H, R)
        Timed.spent += time.perf_counter() - t0
        return nu

    def feedback(self):
        t0 = time.perf_counter()
        fb = super().feedback()
        Timed.spent += time.perf_counter() - t0
        return fb


def batch(traj, hours, runs, aided=True, factory=filters.ErrorStateKF, workers=1, seed=3):
    timing = Timing.for_alignment(CONFIG, 0.01, 60.0, hours * 3600.0)
    ss = np.random.SeedSequence(seed).spawn(runs)
    imu = [np.random.default_rng(s.spawn(3)[0]) for s in ss]
    aid = [np.random.default_rng(s.spawn(3)[1]) for s in ss]
    kw = dict(filter_factory=factory)
    if aided:
        recs = [aids.simulate_gnss(GNSS, traj, np.random.default_rng(s.spawn(3)[2]), CONFIG.duration,
                                   CONFIG.duration + hours * 3600.0) for s in ss]
        kw["navigation_aids"] = lambda r, lay: [measurements.GnssPosition(lay, recs[r], GNSS.lever_arm)]
    return run.align_and_navigate(traj, SPEC, imu_errors.draw(SPEC, imu), imu, aid, CONFIG, timing,
                                  workers=workers, **kw)


def main():
    import argparse
    ap = argparse.ArgumentParser()
    ap.add_argument("--hours", type=float, default=24.0)
    ap.add_argument("--mc-runs", type=int, default=4)
    args = ap.parse_args()
    traj = Trajectory(after_alignment(MotionProfile(lat=36 * u.DEG, speed=10 * u.KNOT,
                                                    heading=40 * u.DEG), CONFIG.duration))
    batch(traj, 0.05, 1)  # compile
    free, t_free = timed(batch, traj, args.hours, 1, aided=False)
    res, t_run = timed(batch, traj, args.hours, 1)
    Timed.spent = 0.0
    _, t_plug = timed(batch, traj, args.hours, 1, factory=Timed)
    filter_s = Timed.spent
    workers = os.cpu_count() or 1
    sc = scenario.load(ROOT / "scenarios/aided/gnss_24h_outage_1h_at_6h.yaml")
    sc = sc.model_copy(update={"navigation": sc.navigation.model_copy(update={"duration_h": args.hours})})
    with tempfile.TemporaryDirectory() as d:
        _, t_mc = timed(montecarlo.simulate, sc.with_analysis(runs=args.mc_runs), Path(d) / "out",
                        workers=workers, progress=False)
    e = res.errors()
    fig = dict(hours=args.hours, run_24h_s=round(t_run, 2) if args.hours == 24.0 else None,
               free_inertial_run_s=round(t_free, 2), run_s=round(t_run, 2),
               mc_runs=args.mc_runs, mc_s=round(t_mc, 2),
               mc100_s=round(t_mc * 100.0 / args.mc_runs, 1),
               filter_own_s=round(filter_s, 2),
               plugin_overhead=round((t_plug - t_free - filter_s) / filter_s, 3),
               pyins_run_24h_s=None,
               final_radial_m=float(e["radial"][0, -1]),
               free_final_radial_m=float(free.errors()["radial"][0, -1]))
    print(f"GNSS-aided ES-KF (15 states), 1 h alignment + {args.hours:g} h at 100 Hz, GNSS 1 Hz")
    print(f"  one run            : {t_run:7.2f} s  (free inertial, the baseline: {t_free:.2f} s)")
    print(f"  {args.mc_runs} runs on {workers} cores: {t_mc:7.2f} s  (100 runs, scaled: {fig['mc100_s']:.0f} s)")
    print(f"  inside the filter  : {filter_s:7.2f} s; the bench around it: "
          f"{fig['plugin_overhead']:.2f} of that")
    print(f"  radial error at the end: {fig['final_radial_m']:.2f} m aided, "
          f"{fig['free_final_radial_m']:.0f} m free")
    emit(fig)


if __name__ == "__main__":
    main()
