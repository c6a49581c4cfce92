"""The linear error model against the nonlinear integrator: the test that ties the halves together.

For single error sources over 24 h the navigation errors of the full nonlinear
strapdown (``insbench.strapdown``, fed with corrupted exact increments) and the
linear prediction of ``insbench.errormodel`` (propagated with the exact per-step
transition matrices of ``insbench.covariance``) must agree within 1 % of the error's
RMS at every epoch, in north and east position and in the attitude error.  The
residual allowed is that of linearisation (second order in errors of ~1e-4 rad)
and of the step-mean F, far below 1 % for a correct model: a wrong sign, a missing
coupling term or a mis-scaled sensor column shows up as a mismatch of order 100 %.
"""

import numpy as np

from insbench import units as u
from insbench.estimation import covariance, errormodel
from insbench.ins import pipeline, strapdown
from insbench.sensors import imu_errors
from insbench.sensors.imu_errors import ImuErrors, ImuSpec
from insbench.truth import trajectory
from insbench.truth.ideal_imu import TruthStream
from insbench.truth.trajectory import Trajectory

from conftest import table4_motions

DAY = 86400.0


def _nonlinear(traj, errors, rate_hz, duration, out_s, vertical=strapdown.HOLD):
    dt = 1.0 / rate_hz
    batch = pipeline.Batch(traj, errors, [np.random.default_rng(i) for i in range(errors.runs)],
                           dt, out_every=int(round(out_s * rate_hz)), vertical=vertical)
    truth, nav = pipeline.simulate(batch, duration, chunk_s=3600.0)
    return pipeline.nav_errors(truth, nav), truth


def _linear_ne(t, x, truth):
    """North/east [m] and phi from linear states x (N+1, n, r), at the truth epochs t[1:]."""
    T = errormodel.position_to_metres(truth[:, trajectory.LAT], truth[:, trajectory.H])
    pos = np.einsum("kij,kjr->kir", T, x[1:, errormodel.POS])
    return pos[:, 0].T, pos[:, 1].T, np.moveaxis(x[1:, errormodel.ATT], 1, 2).transpose(1, 0, 2), pos[:, 2].T


def _assert_close(name, nonlin, lin, frac=0.01):
    rms = np.sqrt(np.mean(nonlin**2))
    worst = np.max(np.abs(nonlin - lin))
    assert worst <= frac * rms, f"{name}: max |nonlinear - linear| = {worst:.4g}, RMS {rms:.4g}"


def test_each_horizontal_bias_axis_stationary(lat):
    """Each gyro bias axis and each horizontal accelerometer bias alone, stationary, 24 h.

    (With the vertical channel held, the z accelerometer bias has no horizontal effect;
    it is tested with the damped loop below.)
    """
    b_g = 0.001 * u.DPH
    b_a = 30 * u.UG
    cases = np.zeros((5, 6))
    cases[:3, :3] = np.eye(3) * b_g
    cases[3:, 3:5] = np.eye(2) * b_a
    errors = ImuErrors.fixed(5, b_g=cases[:, :3], b_a=cases[:, 3:])
    traj = Trajectory(table4_motions(lat)["stationary"])
    err, truth = _nonlinear(traj, errors, 10.0, DAY, 10.0)
    spec = ImuSpec(gyro=imu_errors.SensorSpec(bias=b_g), accel=imu_errors.SensorSpec(bias=b_a))
    layout = errormodel.StateLayout.from_spec(spec)
    x0 = np.zeros((layout.n, 5))
    x0[layout["b_g"].start:layout["b_g"].start + 3, :3] = np.eye(3) * b_g
    x0[layout["b_a"].start:layout["b_a"].start + 2, 3:] = np.eye(2) * b_a
    t, x = covariance.propagate_errors(traj, layout, spec, x0, DAY, step=10.0)
    north, east, phi, _ = _linear_ne(t, x, truth)
    for r, label in enumerate(["gyro x", "gyro y", "gyro z", "accel x", "accel y"]):
        _assert_close(f"{label} north", err["north"][r], north[r])
        _assert_close(f"{label} east", err["east"][r], east[r])
        for i in range(3):
            _assert_close(f"{label} phi[{i}]", err["phi"][r, :, i], phi[r, :, i])


def test_vertical_accel_bias_damped_loop(lat):
    """z accelerometer bias with the damped vertical loop: the height error and its transient."""
    b_a = 100 * u.UG
    errors = ImuErrors.fixed(1, b_a=[0.0, 0.0, b_a])
    traj = Trajectory(table4_motions(lat)["stationary"])
    damped = strapdown.VerticalChannel(strapdown.VERT_DAMPED, 100.0)
    err, truth = _nonlinear(traj, errors, 10.0, 6 * 3600.0, 10.0, damped)
    spec = ImuSpec(accel=imu_errors.SensorSpec(bias=b_a))
    layout = errormodel.StateLayout.from_spec(spec)
    x0 = np.zeros((layout.n, 1))
    x0[layout["b_a"].start + 2] = b_a
    t, x = covariance.propagate_errors(traj, layout, spec, x0, 6 * 3600.0, step=10.0,
                                vertical=damped)
    _, _, _, down = _linear_ne(t, x, truth)
    _assert_close("down", err["down"][0], down[0])


def test_gyro_scale_factor_during_turns(lat):
    """Gyro z scale-factor error during twelve 90 deg turns at 13 deg/s (row 3 of Table 4)."""
    sf = 10 * u.PPM
    K = np.eye(3)
    K[2, 2] += sf
    errors = ImuErrors.fixed(1, K_g=K)
    traj = Trajectory(table4_motions(lat)["turn90_every_2h"])
    err, truth = _nonlinear(traj, errors, 50.0, DAY, 10.0)
    spec = ImuSpec(gyro=imu_errors.SensorSpec(scale_factor=sf))
    layout = errormodel.StateLayout.from_spec(spec)
    x0 = np.zeros((layout.n, 1))
    x0[layout["sf_g"].start + 2] = sf
    t, x = covariance.propagate_errors(traj, layout, spec, x0, DAY, step=10.0, sub_dt=0.02)
    north, east, phi, _ = _linear_ne(t, x, truth)
    _assert_close("north", err["north"][0], north[0])
    _assert_close("east", err["east"][0], east[0])
    _assert_close("heading", err["phi"][0, :, 2], phi[0, :, 2])
    # each 90 deg turn adds -sf * pi/2 to phi_D (computed heading turns 1 + sf as far; in the
    # 10 s around a turn the Earth-rate coupling changes phi by ~Omega * 10 s, i.e. 7e-4 relative)
    t_rec = truth[:, trajectory.T]
    turn_s = 90.0 / 13.0
    for k in range(1, 12):
        start = k * 7200.0 + (k - 1) * turn_s
        before = np.searchsorted(t_rec, start) - 1
        after = np.searchsorted(t_rec, start + turn_s)
        jump = err["phi"][0, after, 2] - err["phi"][0, before, 2]
        assert abs(jump + sf * np.pi / 2) < 0.01 * sf * np.pi / 2


def test_angle_random_walk_realisation(lat):
    """One ARW realisation (fixed seed): the linear model driven by the same noise increments."""
    rate, duration, step = 10.0, DAY, 1.0
    dt = 1.0 / rate
    spec = ImuSpec.from_field_units(arw_dpsh=0.003)
    traj = Trajectory(table4_motions(lat)["stationary"])
    stream = TruthStream(traj, dt, out_every=int(step * rate))
    errors = imu_errors.draw(spec, [np.random.default_rng(7)])
    rng = np.random.default_rng(11)
    n = int(duration * rate)
    dtheta, dv, truth = stream.next(n)
    mt, mv, _ = imu_errors.corrupt(dtheta, dv, dt, errors, 0, rng)
    x = strapdown.initial_state(traj.lat0, traj.lon0, traj.h0, np.zeros(3),
                                np.array([1.0, 0, 0, 0]))
    out = np.empty((strapdown.n_records(0, n, int(step * rate)), strapdown.N_OUT))
    strapdown.integrate(x, mt, mv, dt, int(step * rate), out, *strapdown.HOLD.kernel_args(traj.h0))
    err = pipeline.nav_errors(truth, out[None])
    # drive the linear model with the gyro noise increments resolved in n (C_bn = I here)
    layout = errormodel.StateLayout.from_spec(spec)
    inputs = np.zeros((int(duration / step), layout.n))
    inputs[:, errormodel.ATT] = -(mt - dtheta).reshape(-1, int(step * rate), 3).sum(axis=1)
    t, xl = covariance.propagate_errors(traj, layout, spec, np.zeros(layout.n), duration, step, inputs)
    north, east, phi, _ = _linear_ne(t, xl[:, :, None], truth)
    _assert_close("north", err["north"][0], north[0])
    _assert_close("east", err["east"][0], east[0])
    for i in range(3):
        _assert_close(f"phi[{i}]", err["phi"][0, :, i], phi[0, :, i])
