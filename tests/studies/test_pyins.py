"""The side-by-side with pyins: one of insbench's records (measured IMU increments and a GNSS
record) through pyins's own feedback filter and through insbench's ES-KF.

Both filters see the same data from the same starting state (insbench's INS at the end of
its alignment), so their position errors are close run by run; the issue asks for the
position RMS over the span within 10 % of each other.  Measured: 3.7 % over 30 min at
100 Hz (``benchmarks/bench_aided.py``); here 10 min at 20 Hz, after the first 2 min.
"""

import numpy as np
import pytest

pyins = pytest.importorskip("pyins")

from insbench import units as u  # noqa: E402
from insbench.estimation import alignment, measurements  # noqa: E402
from insbench.studies import pyins_check  # noqa: E402
from insbench.runs import run  # noqa: E402
from insbench.sensors import aids, imu_errors  # noqa: E402
from insbench.sensors.imu_errors import ImuSpec  # noqa: E402
from insbench.timing import Timing  # noqa: E402
from insbench.truth.motions import after_alignment  # noqa: E402
from insbench.truth.trajectory import MotionProfile, Trajectory  # noqa: E402


def test_pyins_and_insbench_on_the_same_record():
    spec = ImuSpec.from_field_units(gyro_bias_dph=0.0011, arw_dpsh=0.0011, accel_bias_ug=30)
    config = alignment.AlignmentConfig(duration=1200.0, coarse=300.0, method="inertial",
                                       velocity_sigma=0.05, filter_states=("b_g", "b_a"))
    gnss = aids.GnssSpec(rate_hz=1.0, sigma_white=(1.5, 1.5, 1.5), lever_arm=(20.0, 0.0, -25.0))
    traj = Trajectory(after_alignment(MotionProfile(lat=36 * u.DEG, speed=10 * u.KNOT,
                                                    heading=40 * u.DEG), config.duration))
    dt, minutes = 0.05, 10.0
    timing = Timing.for_alignment(config, dt, 1.0, minutes * 60.0)
    t0, t1 = config.duration, config.duration + minutes * 60.0

    def imu_rngs():
        return [np.random.default_rng(7)]
    rec = aids.simulate_gnss(gnss, traj, np.random.default_rng(8), t0, t1)
    rngs = imu_rngs()
    res = run.align_and_navigate(traj, spec, imu_errors.draw(spec, rngs), rngs,
                                 [np.random.default_rng(9)], config, timing,
                                 navigation_aids=lambda r, lay: [measurements.GnssPosition(lay, rec, gnss.lever_arm)])
    dtheta, dv = pyins_check.measured_increments(traj, spec, imu_rngs(), dt, int(round(t1 / dt)))
    start = res.nav[0, 0]
    trajectory = pyins_check.run_pyins(start, pyins_check.initial_sigmas(res.seq.P_f_end, start[1], start[3]),
                                         dtheta, dv, dt, int(round(t0 / dt)), rec, 1.5, gnss.lever_arm, spec)
    t = res.truth[:, 0]
    keep = t >= t0 + 120.0
    pn, pe = pyins_check.horizontal_errors(trajectory, traj, t[keep])
    e = res.errors()
    rms_insbench = np.sqrt(np.mean(e["north"][0, keep] ** 2 + e["east"][0, keep] ** 2))
    rms_pyins = np.sqrt(np.mean(pn**2 + pe**2))
    assert rms_insbench < 2.0  # aided: the GNSS noise filtered, not an INS drift
    assert rms_pyins == pytest.approx(rms_insbench, rel=0.10), (rms_pyins, rms_insbench)
