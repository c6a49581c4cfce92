"""Perfect-sensor runs: the integrator's own error budget (conservation check)."""

import time

import numpy as np

from insbench import units
from insbench.ins import pipeline
from insbench.sensors import imu_errors
from insbench.truth.motions import table4_motions
from insbench.truth.trajectory import Trajectory


def perfect_sensor_drift(motion="stationary", lat_deg=36.0, hours=24.0, rate_hz=100.0,
                         out_interval_s=60.0):
    """Integrate exact increments of a named Table 4 motion; the largest errors (dict, SI)."""
    traj = Trajectory(table4_motions(lat_deg * units.DEG)[motion])
    return dict(motion=motion, **trajectory_drift(traj, lat_deg, hours, rate_hz, out_interval_s))


def scenario_drift(sc):
    """The same for a scenario's own truth (its site, motion and sea state, the alignment in
    front), over the alignment and the navigation, at its IMU rate and output interval."""
    hours = sc.alignment.duration_h + sc.navigation.duration_h
    return dict(motion=sc.name, **trajectory_drift(sc.trajectory(), sc.site.lat_deg, hours,
                                                   sc.imu.rate_hz, sc.imu.output_interval_s,
                                                   sc.table_schedule()))


def trajectory_drift(traj, lat_deg, hours, rate_hz, out_interval_s, table=None):
    """Perfect sensors on ``traj`` for ``hours`` at ``rate_hz``, the strapdown started on the
    truth (on the turntable ``table`` if given, the attitude errors then the IMU's): the
    largest errors (dict, SI) and the wall time."""
    dt = 1.0 / rate_hz
    out_every = max(1, int(round(out_interval_s / dt)))
    batch = pipeline.Batch(traj, imu_errors.ImuErrors.fixed(1), [np.random.default_rng(0)], dt,
                           out_every=out_every, table=table)
    duration = round(hours * 3600.0 * rate_hz) * dt
    t0 = time.perf_counter()
    truth, nav = pipeline.simulate(batch, duration)
    wall = time.perf_counter() - t0
    e = pipeline.nav_errors(truth, nav, table)
    return dict(
        lat_deg=lat_deg, hours=hours, rate_hz=rate_hz,
        samples=int(round(duration / dt)),
        max_horizontal_error_m=float(np.max(e["radial"], initial=0.0)),
        final_horizontal_error_m=float(e["radial"][0, -1]) if e["radial"].size else 0.0,
        max_attitude_error_rad=float(np.max(np.abs(e["phi"]), initial=0.0)),
        max_velocity_error_mps=float(max(np.max(np.abs(e[k]), initial=0.0) for k in ("v_N", "v_E"))),
        wall_s=wall,
    )
