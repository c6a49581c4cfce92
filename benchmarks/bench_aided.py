"""GNSS-aided navigation: insbench's ES-KF (compiled and driven), a Python filter's overhead,
a 100-run Monte-Carlo, and pyins's feedback filter on the same record, timed.

    python benchmarks/bench_aided.py [--hours 24] [--mc-runs 10] [--pyins-minutes 30]
                                     [--ukf-minutes 20]

The case: 1 h alignment underway + 24 h (``--hours``; ``run_24h_s`` only at 24) at 100 Hz,
GNSS position at 1 Hz (1.5 m per axis, antenna 20 m forward and 25 m up), the ES-KF with
15 states (navigation, gyro and accelerometer biases), 10 kn on 040 deg, one core.

* ``run_24h_s``: the default filter, the realizable ES-KF (its model at its own INS, its own
  P) on the compiled path; baseline in the same run: the same run free-inertial
  (``free_inertial_run_s``: truth, corruption, integration, no filter after the alignment),
  the truth-linearised ES-KF on the compiled path (``truth_linearised_run_s``: its model
  along the truth, its alignment's gains shared; ``realizable_over_truth`` the ratio, target
  <= 2) and the realizable ES-KF driven through the interface from Python
  (``driven_run_s``: filterpy's arithmetic, one Python call per verb);
* ``plugin_overhead``: the bench's time around a Python filter plugged in through the
  public interface (measurement models, stacking, feedback, the Interval), the IMU
  integration of the free-inertial baseline taken off, as a fraction of the time inside the
  filter's own methods; for the driven ES-KF over ``--hours`` and for the UKF of
  ``examples/filters/ukf.py`` over ``--ukf-minutes`` of navigation;
* ``mc100_s``: ``insbench run``'s Monte-Carlo of ``scenarios/aided/gnss_24h_outage_1h_at_6h.yaml``
  (its navigation set to ``--hours``) with ``--mc-runs`` runs on the machine's cores
  (worker processes), scaled to 100 runs (runs are independent: linear);
* ``pyins_run_24h_s``: pyins's ``run_feedback_filter`` on the same run's measured
  increments and GNSS record (``insbench.studies.pyins_check``) over ``--pyins-minutes``
  after the alignment, scaled to 24 h (pyins is linear in the samples; at 24 h it takes over
  an hour); ``pyins_speedup`` = that / ``run_24h_s``; ``pyins_rms_m`` and
  ``insbench_rms_m``: the horizontal position RMS of the two over that span (after 2 min),
  against the same truth.
"""

import os
from pathlib import Path
import sys
import tempfile
import time

from _common import emit, timed

import numpy as np  # noqa: E402

from insbench import scenario, units as u  # noqa: E402
from insbench.estimation import alignment, filters, measurements  # noqa: E402
from insbench.studies import pyins_check  # noqa: E402
from insbench.runs import filter_choice, montecarlo, run  # noqa: E402
from insbench.sensors import aids, imu_errors  # noqa: E402
from insbench.sensors.imu_errors import ImuSpec  # noqa: E402
from insbench.timing import Timing  # noqa: E402
from insbench.truth.motions import after_alignment  # noqa: E402
from insbench.truth.trajectory import MotionProfile, Trajectory  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
SPEC = ImuSpec.from_field_units(gyro_bias_dph=0.0011, arw_dpsh=0.0011, accel_bias_ug=30)
CONFIG = alignment.AlignmentConfig(duration=3600.0, coarse=600.0, method="inertial",
                                   velocity_sigma=0.05, filter_states=("b_g", "b_a"))
GNSS = aids.GnssSpec(rate_hz=1.0, sigma_white=(1.5, 1.5, 1.5), lever_arm=(20.0, 0.0, -25.0))
DT = 0.01


def timed_filter(base):
    """``base`` with the time inside its own methods counted in ``spent``."""
    class Timed(base):  # (not compiled: a subclass is driven unless it says otherwise)
        spent = 0.0

    own = base.propagate is not filters.NavigationFilter.propagate  # propagate calls predict
    for verb in ("propagate" if own else "predict", "update", "feedback"):
        def wrap(self, *a, _f=getattr(base, verb)):
            t0 = time.perf_counter()
            try:
                return _f(self, *a)
            finally:
                Timed.spent += time.perf_counter() - t0
        setattr(Timed, verb, wrap)
    return Timed


def streams(runs, seed=3):
    ss = np.random.SeedSequence(seed).spawn(runs)
    return [[np.random.default_rng(s.spawn(3)[i]) for s in ss] for i in range(3)]


def batch(traj, hours, runs=1, aided=True, factory=filters.ErrorStateKF, seed=3):
    timing = Timing.for_alignment(CONFIG, DT, 60.0, hours * 3600.0)
    imu, aid, gnss = streams(runs, seed)
    kw = dict(filter_factory=factory)
    recs = None
    if aided:
        recs = [aids.simulate_gnss(GNSS, traj, g, CONFIG.duration, CONFIG.duration + hours * 3600.0)
                for g in gnss]
        kw["navigation_aids"] = lambda r, lay: [measurements.GnssPosition(lay, recs[r], GNSS.lever_arm)]
    res = run.align_and_navigate(traj, SPEC, imu_errors.draw(SPEC, imu), imu, aid, CONFIG, timing,
                                 workers=1, **kw)
    return res, recs


def overhead(traj, hours, base, free_s):
    """(bench overhead / filter time, filter time [s], run time [s]) for a Python filter;
    free_s: the free-inertial run of the same length (the IMU integration it also pays)."""
    Timed = timed_filter(base)
    _, t = timed(batch, traj, hours, factory=Timed)
    return (t - free_s - Timed.spent) / Timed.spent, Timed.spent, t


def side_by_side(traj, minutes):
    """pyins and insbench on run 0's record over ``minutes`` after the alignment."""
    hours = minutes / 60.0
    (res, recs), t_ins = timed(batch, traj, hours)
    imu, _, _ = streams(1)
    n = int(round((CONFIG.duration + hours * 3600.0) / DT))
    dtheta, dv = pyins_check.measured_increments(traj, SPEC, imu, DT, n)
    start = res.nav[0, 0]
    sigmas = pyins_check.initial_sigmas(res.seq.P_f_end, start[1], start[3])
    trajectory, t_pyins = timed(pyins_check.run_pyins, start, sigmas, dtheta, dv, DT,
                                int(round(CONFIG.duration / DT)), recs[0], GNSS.sigma_white[0],
                                GNSS.lever_arm, SPEC)
    t = res.truth[:, 0]
    keep = t >= CONFIG.duration + 120.0
    pn, pe = pyins_check.horizontal_errors(trajectory, traj, t[keep])
    e = res.errors()
    rms = (float(np.sqrt(np.mean(e["north"][0, keep] ** 2 + e["east"][0, keep] ** 2))),
           float(np.sqrt(np.mean(pn**2 + pe**2))))
    return t_pyins, t_ins, rms


def main():
    import argparse
    ap = argparse.ArgumentParser()
    ap.add_argument("--hours", type=float, default=24.0)
    ap.add_argument("--mc-runs", type=int, default=10)
    ap.add_argument("--pyins-minutes", type=float, default=30.0)
    ap.add_argument("--ukf-minutes", type=float, default=20.0)
    args = ap.parse_args()
    traj = Trajectory(after_alignment(MotionProfile(lat=36 * u.DEG, speed=10 * u.KNOT,
                                                    heading=40 * u.DEG), CONFIG.duration))
    ukf = filter_choice.factory(str(ROOT / "examples/filters/ukf.py:NavigationUKF"))
    for fac in (filters.ErrorStateKF, filters.TruthLinearisedKF, filters.driven(filters.ErrorStateKF),
                ukf):  # compile, warm the caches
        batch(traj, 0.02, factory=fac)
    (free, _), t_free = timed(batch, traj, args.hours, aided=False)
    (res, _), t_run = timed(batch, traj, args.hours)
    (res_truth, _), t_truth = timed(batch, traj, args.hours, factory=filters.TruthLinearisedKF)
    _, t_driven = timed(batch, traj, args.hours, factory=filters.driven(filters.ErrorStateKF))
    _, t_free_ukf = timed(batch, traj, args.ukf_minutes / 60.0, aided=False)
    oh_eskf, own_eskf, _ = overhead(traj, args.hours, filters.ErrorStateKF, t_free)
    oh_ukf, own_ukf, t_ukf = overhead(traj, args.ukf_minutes / 60.0, ukf, t_free_ukf)
    workers = os.cpu_count() or 1
    sc = scenario.load(ROOT / "scenarios/aided/gnss_24h_outage_1h_at_6h.yaml")
    sc = sc.with_navigation(args.hours)
    with tempfile.TemporaryDirectory() as d:
        _, t_mc = timed(montecarlo.simulate, sc.with_analysis(runs=args.mc_runs), Path(d) / "out",
                        workers=workers, progress=False)
    t_pyins, t_ins_span, (rms_ins, rms_pyins) = side_by_side(traj, args.pyins_minutes)
    pyins_24h = t_pyins * 24 * 60 / args.pyins_minutes
    e = res.errors()
    fig = dict(hours=args.hours, run_24h_s=round(t_run, 2) if args.hours == 24.0 else None,
               run_s=round(t_run, 2), free_inertial_run_s=round(t_free, 2),
               truth_linearised_run_s=round(t_truth, 2),
               realizable_over_truth=round(t_run / t_truth, 2),
               realizable_vs_truth_final_radial_m=float(abs(res.errors()["radial"][0, -1]
                                                            - res_truth.errors()["radial"][0, -1])),
               driven_run_s=round(t_driven, 2),
               plugin_overhead=round(oh_eskf, 3), plugin_filter_s=round(own_eskf, 2),
               plugin_overhead_ukf=round(oh_ukf, 3), ukf_filter_s=round(own_ukf, 2),
               ukf_minutes=args.ukf_minutes, ukf_run_s=round(t_ukf, 2),
               mc_runs=args.mc_runs, mc_workers=workers, mc_s=round(t_mc, 2),
               mc100_s=round(t_mc * 100.0 / args.mc_runs, 1),
               pyins_minutes=args.pyins_minutes, pyins_s=round(t_pyins, 2),
               insbench_span_s=round(t_ins_span, 2), pyins_run_24h_s=round(pyins_24h, 1),
               pyins_speedup=round(pyins_24h / t_run, 1) if args.hours == 24.0 else None,
               insbench_rms_m=round(rms_ins, 4), pyins_rms_m=round(rms_pyins, 4),
               final_radial_m=float(e["radial"][0, -1]),
               free_final_radial_m=float(free.errors()["radial"][0, -1]))
    print(f"GNSS-aided ES-KF (15 states), 1 h alignment + {args.hours:g} h at 100 Hz, GNSS 1 Hz")
    print(f"  one run, compiled ES-KF : {t_run:7.2f} s  (free inertial, the baseline: {t_free:.2f} s; "
          f"the ES-KF driven from Python: {t_driven:.2f} s)")
    print(f"  truth-linearised ES-KF  : {t_truth:7.2f} s  (the realizable one takes {t_run / t_truth:.2f} x; "
          f"final radial errors differ by {fig['realizable_vs_truth_final_radial_m']:.3g} m)")
    print(f"  Python filter overhead  : {oh_eskf:.3f} of the ES-KF's own {own_eskf:.1f} s; "
          f"{oh_ukf:.3f} of the UKF's own {own_ukf:.1f} s ({args.ukf_minutes:g} min)")
    print(f"  {args.mc_runs} runs on {workers} cores : {t_mc:7.2f} s  (100 runs, scaled: {fig['mc100_s']:.0f} s)")
    print(f"  pyins, {args.pyins_minutes:g} min of the same record: {t_pyins:.1f} s (24 h scaled: "
          f"{pyins_24h:.0f} s); position RMS insbench {rms_ins:.3f} m, pyins {rms_pyins:.3f} m")
    print(f"  radial error at the end: {fig['final_radial_m']:.2f} m aided, "
          f"{fig['free_final_radial_m']:.0f} m free")
    emit(fig)


if __name__ == "__main__":
    sys.exit(main())
