"""A side-by-side with pyins (``python-ins``): one of insbench's records through pyins's
feedback filter, its result back in insbench's terms.

insbench simulates and runs a GNSS-aided run as usual (alignment, then its ES-KF); the
run's *measured* IMU increments (corrupted, before the bias compensation the INS applies)
are regenerated bit-identically from the run's seed (``measured_increments``), and, with
the same GNSS record, handed to ``pyins.filters.run_feedback_filter`` from the state
insbench's INS had at the end of its alignment.  Both results are compared with the same
truth.

Conventions, converted here and only here:

* position: insbench geodetic lat, lon [rad], height h [m, up]; pyins ``lat``, ``lon``
  [deg], ``alt`` [m, up];
* velocity: NED [m/s] in both (``VN``, ``VE``, ``VD``);
* attitude: insbench q_bn (scalar first) = C_bn = Rz(yaw) Ry(pitch) Rx(roll); pyins
  ``roll``, ``pitch``, ``heading`` [deg] with the same C_nb = scipy's extrinsic 'xyz';
* body axes: forward, right, down in both;
* IMU: insbench hands raw increments per sample (its strapdown applies the coning and
  sculling corrections with its previous-sample memory); pyins takes increments already
  corrected, made by ``pyins.strapdown.compute_increments_from_imu(imu, 'increment')``
  from the raw ones (a linear model of rate and specific force over two samples); its
  readings are indexed by the end time of each sample, one sample before the start added;
* sensor models: SI in both; pyins's ``EstimationModel(bias_sd, noise)`` gets the spec's
  bias sigma and white noise (ARW [rad/sqrt(s)], VRW [m/s/sqrt(s)]);
* the filter: pyins's error state has the position in NED metres and estimates the
  altitude (no vertical-channel hold); its initial sigmas are scalars (one for position,
  velocity, level, azimuth), taken from insbench's filter at the end of the alignment as the
  RMS of its per-axis sigmas; its biases start at zero (insbench's ES-KF carries the
  estimates of its alignment on).
"""

import numpy as np
import pandas as pd

from insbench import earth
from insbench.attitude import dcm_to_euler, quat_to_dcm
from insbench.estimation import errormodel
from insbench.ins import pipeline, strapdown
from insbench.sensors import imu_errors
from insbench.truth import trajectory as truth_cols
from insbench.truth.ideal_imu import TruthStream


def measured_increments(trajectory, spec, imu_rngs, dt, n_samples, run=0):
    """(dtheta, dv) (n_samples, 3): run ``run``'s measured (corrupted, uncompensated)
    increments from t = 0, from fresh Generators in the state the run's had (its errors drawn
    from them first, as ``imu_errors.draw`` did for the run; the run then corrupts its samples
    in order, whatever the chunks, so these are the increments its INS was given, before its
    bias compensation)."""
    batch = pipeline.Batch(trajectory, imu_errors.draw(spec, imu_rngs), imu_rngs, dt, 1)
    dtheta, dv, _ = TruthStream(trajectory, dt, out_every=n_samples).next(n_samples)
    mt, mv = batch.measure(run, dtheta, dv)
    return np.array(mt), np.array(mv)


def pva(ins_record):
    """pyins's position-velocity-attitude (a Series named by its time) of an insbench
    navigation record (``strapdown.OUT_COLUMNS``)."""
    r = np.asarray(ins_record)
    yaw, pitch, roll = dcm_to_euler(quat_to_dcm(r[strapdown.O_Q]))
    return pd.Series({"lat": np.rad2deg(r[strapdown.O_LAT]), "lon": np.rad2deg(r[strapdown.O_LON]),
                      "alt": r[strapdown.O_H], "VN": r[strapdown.O_VN], "VE": r[strapdown.O_VE],
                      "VD": r[strapdown.O_VD], "roll": np.rad2deg(roll),
                      "pitch": np.rad2deg(pitch), "heading": np.rad2deg(yaw) % 360.0},
                     name=float(r[strapdown.O_T]))


def initial_sigmas(P_f, lat, h):
    """pyins's scalar initial sigmas (position [m], velocity [m/s], level and azimuth
    [deg]) from insbench's filter covariance P_f (its layout), each the RMS of the axes."""
    T = errormodel.position_to_metres(np.array([lat]), np.array([h]))[0]
    P_pos = T @ P_f[errormodel.POS, errormodel.POS] @ T.T
    var = np.diag(P_f)
    return dict(position_sd=float(np.sqrt(np.trace(P_pos) / 3.0)),
                velocity_sd=float(np.sqrt(np.mean(var[errormodel.VEL]))),
                level_sd=float(np.rad2deg(np.sqrt(np.mean(var[errormodel.PHIN:errormodel.PHID])))),
                azimuth_sd=float(np.rad2deg(np.sqrt(var[errormodel.PHID]))))


def run_pyins(start_record, sigmas, dtheta, dv, dt, k_start, gnss, gnss_sd, lever_arm, spec,
              time_step=1.0):
    """pyins's feedback filter from insbench's INS record at the end of the alignment (at
    sample k_start) over the measured increments after it (dtheta, dv (N, 3) from t = 0),
    aided by the GNSS record (``sensors.aids.GnssRecord``) with sd ``gnss_sd`` [m] and the
    antenna's lever arm [m].  Returns pyins's trajectory (DataFrame indexed by time)."""
    import pyins
    k = np.arange(k_start - 1, len(dtheta))  # one sample before the start
    imu = pd.DataFrame(np.hstack([dtheta[k], dv[k]]), index=(k + 1) * dt,
                       columns=["gyro_x", "gyro_y", "gyro_z", "accel_x", "accel_y", "accel_z"])
    increments = pyins.strapdown.compute_increments_from_imu(imu, "increment")
    ok = gnss.valid & (gnss.t > k_start * dt)
    data = pd.DataFrame({"lat": np.rad2deg(gnss.lat[ok]), "lon": np.rad2deg(gnss.lon[ok]),
                         "alt": gnss.h[ok]}, index=gnss.t[ok])
    position = pyins.measurements.Position(data, gnss_sd, np.asarray(lever_arm, dtype=float))
    gyro = pyins.inertial_sensor.EstimationModel(bias_sd=spec.gyro.bias, noise=spec.gyro.noise)
    accel = pyins.inertial_sensor.EstimationModel(bias_sd=spec.accel.bias, noise=spec.accel.noise)
    out = pyins.filters.run_feedback_filter(pva(start_record), increments=increments,
                                            gyro_model=gyro, accel_model=accel,
                                            measurements=[position], time_step=time_step, **sigmas)
    return out.trajectory


def horizontal_errors(trajectory_df, truth_trajectory, times):
    """(north, east) [m] of pyins's trajectory against insbench's truth at ``times`` [s]."""
    est = trajectory_df.reindex(times, method="nearest", tolerance=1e-6)
    truth = truth_trajectory.at(times)
    lat, lon = np.deg2rad(est["lat"].to_numpy()), np.deg2rad(est["lon"].to_numpy())
    R_N, R_E = earth.radii(truth[:, truth_cols.LAT])
    h = truth[:, truth_cols.H]
    return ((lat - truth[:, truth_cols.LAT]) * (R_N + h),
            (lon - truth[:, truth_cols.LON]) * (R_E + h) * np.cos(truth[:, truth_cols.LAT]))
