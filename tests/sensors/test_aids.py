"""Aiding sensors simulated from the truth: their error statistics, lever arms and outages.

Statistical tolerances (fixed seeds): a mean within 3 sigma / sqrt(n); a variance of n
independent samples inside the two-sided 99 % chi-square band of n - 1 degrees of freedom;
for a Gauss-Markov sequence, whose samples are correlated, the variance within 3 standard
errors sqrt(2 / n_eff) with n_eff = n dt / (2 tau), and the correlation time from the lag-1
autocorrelation of many sequences, whose standard error is given in the test.
"""

import numpy as np
import pytest
from scipy import stats

from insbench import earth, units as u
from insbench.attitude import euler_to_dcm
from insbench.sensors import aids
from insbench.truth import trajectory as truth_cols
from insbench.truth.trajectory import MotionProfile, SeaState, Sinusoid, Swing, Trajectory

from conftest import LAT

DAY = 86400.0


def _moving():
    """10 kn on 030 deg swinging +-20 deg, rolling and pitching: every rate term non-zero."""
    sea = SeaState(roll=(Sinusoid(5 * u.DEG, 10.0, 0.3),), pitch=(Sinusoid(2 * u.DEG, 7.0, 1.1),),
                   heave=(Sinusoid(1.0, 8.0),))
    return Trajectory(MotionProfile(lat=LAT, heading=30 * u.DEG, speed=10 * u.KNOT, sea=sea,
                                    heading_segments=(Swing(20 * u.DEG, 600.0, DAY, wave="sine"),)))


def _chi2_ok(x, sigma, q=0.99):
    n = x.size
    s = np.sum((x - x.mean()) ** 2) / sigma**2
    lo, hi = stats.chi2.ppf([(1 - q) / 2, (1 + q) / 2], n - 1)
    return lo < s < hi


def _ned_of(truth, lat, lon, h):
    R_N, R_E = earth.radii(truth[:, truth_cols.LAT])
    hh = truth[:, truth_cols.H]
    return np.column_stack([(lat - truth[:, truth_cols.LAT]) * (R_N + hh),
                            (lon - truth[:, truth_cols.LON]) * (R_E + hh) * np.cos(truth[:, truth_cols.LAT]),
                            -(h - hh)])


def test_gnss_white_position_errors():
    """The antenna position minus the truth (read back from lat, lon, h, not from the drawn
    errors): mean and variance per axis."""
    spec = aids.GnssSpec(sigma_white=(1.5, 2.0, 3.0))
    traj = Trajectory(MotionProfile(lat=LAT))
    rec = aids.simulate_gnss(spec, traj, np.random.default_rng(1), 0.0, DAY)
    assert len(rec.t) == 86400 and rec.t[0] == 1.0 and rec.t[-1] == DAY
    e = _ned_of(traj.at(rec.t), rec.lat, rec.lon, rec.h)
    for i, s in enumerate(spec.sigma_white):
        assert abs(e[:, i].mean()) < 3 * s / np.sqrt(len(e))
        assert _chi2_ok(e[:, i], s)
    np.testing.assert_allclose(e, rec.error_ned, atol=1e-6)
    assert np.allclose(rec.reported_sigma, spec.sigma_white) and rec.v_n is None


def test_gauss_markov_variance_and_correlation_time():
    """sigma 1 m, tau 300 s at 1 Hz, 20 sequences of a day: variance within 3 s.e. (n_eff =
    n dt / (2 tau) = 2880 per sequence), tau from the pooled lag-1 autocorrelation within 10 %
    (its s.e. is sqrt((1 - phi^2) / n) in phi, 1.8 % in tau here)."""
    tau, dt, n, runs = 300.0, 1.0, 86400, 20
    rng = np.random.default_rng(7)
    m = np.concatenate([aids.gauss_markov(rng, n, [1.0], tau, dt)[:, 0] for _ in range(runs)])
    n_eff = runs * n * dt / (2 * tau)
    assert abs(m.var() - 1.0) < 3 * np.sqrt(2.0 / n_eff)
    x = m.reshape(runs, n)
    phi = np.sum(x[:, 1:] * x[:, :-1]) / np.sum(x[:, :-1] ** 2)
    assert -dt / np.log(phi) == pytest.approx(tau, rel=0.10)
    se_tau = dt / (phi * np.log(phi) ** 2) * np.sqrt((1 - phi**2) / (runs * n))
    assert se_tau < 0.1 * tau / 3  # the 10 % is at least 3 standard errors


def test_gnss_lever_arm_and_velocity():
    """Antenna at l_b: its position is the IMU's plus C_bn l_b; its velocity is v + C_bn
    (omega_eb x l_b), checked against the derivative of C_bn l_b by Richardson-extrapolated
    central differences of the exact attitude (independent of the body rates) to 1e-9 m/s."""
    traj = _moving()
    arm = (12.0, -3.0, -25.0)
    spec = aids.GnssSpec(sigma_white=(0.0, 0.0, 0.0), velocity_sigma=1e-300, lever_arm=arm)
    rec = aids.simulate_gnss(spec, traj, np.random.default_rng(0), 100.0, 160.0)
    truth = traj.at(rec.t)
    C = euler_to_dcm(truth[:, truth_cols.YAW], truth[:, truth_cols.PITCH], truth[:, truth_cols.ROLL])
    np.testing.assert_allclose(_ned_of(truth, rec.lat, rec.lon, rec.h), C @ np.array(arm), atol=1e-6)

    def arm_n(t):
        x = traj.at(np.atleast_1d(t))
        return euler_to_dcm(x[:, truth_cols.YAW], x[:, truth_cols.PITCH], x[:, truth_cols.ROLL]) @ np.array(arm)

    def d(t, h):
        return (arm_n(t + h) - arm_n(t - h)) / (2 * h)
    h = 1e-2
    want = np.array([(4 * d(t, h / 2) - d(t, h))[0] / 3 for t in rec.t])
    v = truth[:, truth_cols.VEL]
    w_en = earth.omega_en_n(truth[:, truth_cols.LAT], truth[:, truth_cols.H], v)
    # d/dt(C_bn l) = C_bn (omega_nb x l); the transport term omega_en x (C_bn l) completes v_l
    want += np.cross(w_en, C @ np.array(arm))
    np.testing.assert_allclose(rec.v_n - v, want, atol=1e-9, rtol=0)
    assert np.max(np.abs(want)) > 0.1  # a lever arm that matters


def test_body_rates_are_the_attitude_derivative():
    """skew(omega_nb^b) = C_bn^T dC_bn/dt, the derivative by Richardson central differences."""
    traj = _moving()
    t = np.array([50.0, 333.3, 1234.5])

    def C(tt):
        x = traj.at(np.atleast_1d(tt))
        return euler_to_dcm(x[:, truth_cols.YAW], x[:, truth_cols.PITCH], x[:, truth_cols.ROLL])[0]
    for tk, w in zip(t, traj.body_rates_at(t)):
        dC = lambda h: (C(tk + h) - C(tk - h)) / (2 * h)  # noqa: E731
        W = C(tk).T @ (4 * dC(5e-3) - dC(1e-2)) / 3
        np.testing.assert_allclose([W[2, 1], W[0, 2], W[1, 0]], w, atol=1e-11)


def test_speed_log_sees_the_current_it_cannot_tell_apart():
    """No scale factor, bias or lever arm: speed - (V - c . fwd) is the white noise alone."""
    c = (0.3, -0.2)
    traj = Trajectory(MotionProfile(lat=LAT, heading=30 * u.DEG, speed=10 * u.KNOT))
    spec = aids.SpeedLogSpec(sigma=0.05, current=c)
    rec = aids.simulate_speed_log(spec, traj, np.random.default_rng(3), 0.0, 20000.0)
    fwd = np.array([np.cos(30 * u.DEG), np.sin(30 * u.DEG)])
    r = rec.speed - (10 * u.KNOT - fwd @ np.array(c))
    assert abs(r.mean()) < 3 * 0.05 / np.sqrt(r.size) and _chi2_ok(r, 0.05)


def test_speed_log_scale_factor_and_bias_are_drawn_once_per_run():
    traj = Trajectory(MotionProfile(lat=LAT, speed=10 * u.KNOT))
    spec = aids.SpeedLogSpec(sigma=0.0, bias_sigma=0.1, scale_factor_sigma=0.01)
    rec = aids.simulate_speed_log(spec, traj, np.random.default_rng(5), 0.0, 600.0)
    np.testing.assert_allclose(rec.speed, (1 + rec.scale_factor) * 10 * u.KNOT + rec.bias, rtol=1e-12)
    ks = [aids.simulate_speed_log(spec, traj, np.random.default_rng(s), 0.0, 10.0).scale_factor
          for s in range(400)]
    assert _chi2_ok(np.array(ks), 0.01)


def test_dvl_body_velocity_and_misalignment():
    """DVL at the IMU, no noise: v_b = (1 + k) (I - [mu x]) C_bn^T v; with noise only, the
    residual has the stated sigma."""
    traj = _moving()
    spec = aids.DvlSpec(sigma=0.0, scale_factor_sigma=0.005, misalignment_sigma=1e-3)
    rec = aids.simulate_dvl(spec, traj, np.random.default_rng(2), 0.0, 300.0)
    truth = traj.at(rec.t)
    C = euler_to_dcm(truth[:, truth_cols.YAW], truth[:, truth_cols.PITCH], truth[:, truth_cols.ROLL])
    vb = np.einsum("kji,kj->ki", C, truth[:, truth_cols.VEL])
    want = (1 + rec.scale_factor) * (vb - np.cross(rec.misalignment, vb))
    np.testing.assert_allclose(rec.v_b, want, atol=1e-12)
    noisy = aids.simulate_dvl(aids.DvlSpec(sigma=0.02), traj, np.random.default_rng(4), 0.0, 20000.0)
    r = noisy.v_b - np.einsum("kji,kj->ki", *(lambda x: (euler_to_dcm(
        x[:, truth_cols.YAW], x[:, truth_cols.PITCH], x[:, truth_cols.ROLL]), x[:, truth_cols.VEL]))(
        traj.at(noisy.t)))
    for i in range(3):
        assert abs(r[:, i].mean()) < 3 * 0.02 / np.sqrt(len(r)) and _chi2_ok(r[:, i], 0.02)


def test_outages_deliver_nothing_inside_and_everything_outside():
    o = aids.Outages(windows=((6 * 3600.0, 7 * 3600.0),), period=600.0, length=60.0, start=1800.0)
    t = aids.epochs(1.0, 0.0, 3 * 3600.0 + 8 * 3600.0)
    inside = o.inside(t)
    want = ((t >= 6 * 3600.0) & (t < 7 * 3600.0)) | ((t >= 1800.0) & ((t - 1800.0) % 600.0 < 60.0))
    assert np.array_equal(inside, want) and inside.any() and (~inside).any()
    rec = aids.simulate_gnss(aids.GnssSpec(outages=o), Trajectory(MotionProfile(lat=LAT)),
                             np.random.default_rng(0), 0.0, 11 * 3600.0)
    assert np.array_equal(rec.valid, ~o.inside(rec.t))
    assert not rec.valid[(rec.t >= 6 * 3600.0) & (rec.t < 7 * 3600.0)].any()


def test_an_aid_is_its_seed():
    spec = aids.GnssSpec(sigma_gm=(1.0, 1.0, 2.0), outlier_probability=0.01, outlier_sigma=30.0)
    traj = Trajectory(MotionProfile(lat=LAT))
    a, b = (aids.simulate_gnss(spec, traj, np.random.default_rng(9), 0.0, 3600.0) for _ in range(2))
    assert np.array_equal(a.error_ned, b.error_ned)
    c = aids.simulate_gnss(spec, traj, np.random.default_rng(10), 0.0, 3600.0)
    assert not np.array_equal(a.error_ned, c.error_ned)


def test_an_aid_given_the_truth_at_its_epochs_measures_the_same():
    """Each simulator handed ``truth_at_epochs`` (a batch's one evaluation) gives exactly the
    record it computes by itself, with a lever arm and a moving ship (every truth term used)."""
    traj, arm, span = _moving(), (20.0, 5.0, -22.0), (10.0, 200.0)
    for simulate, spec in ((aids.simulate_gnss, aids.GnssSpec(sigma_gm=(1.0, 1.0, 2.0), lever_arm=arm,
                                                              velocity_sigma=0.1)),
                           (aids.simulate_speed_log, aids.SpeedLogSpec(lever_arm=arm, current_gm_sigma=0.1)),
                           (aids.simulate_dvl, aids.DvlSpec(lever_arm=arm, rate_hz=2.0))):
        at = aids.truth_at_epochs(spec.rate_hz, traj, *span)
        a = simulate(spec, traj, np.random.default_rng(3), *span)
        b = simulate(spec, traj, np.random.default_rng(3), *span, at)
        for name, value in vars(a).items():
            assert np.array_equal(value, getattr(b, name)), (simulate.__name__, name)


def test_gnss_position_model_linearises_the_antenna_position():
    """GnssPosition's z against an INS with known errors (position 10 m, attitude 1 mrad,
    antenna 30 m away) equals H x to second order (phi^2 l = 3e-5 m), with the sign of
    the convention (computed minus true); inside an outage it gives nothing."""
    from insbench.attitude import euler_to_quat
    from insbench.estimation import errormodel, measurements
    from insbench.ins import strapdown
    from insbench.sensors.imu_errors import ImuSpec
    traj = _moving()
    arm = (20.0, 5.0, -22.0)
    spec = aids.GnssSpec(sigma_white=(0.0, 0.0, 0.0), lever_arm=arm,
                         outages=aids.Outages(windows=((50.0, 60.0),)))
    rec = aids.simulate_gnss(spec, traj, np.random.default_rng(0), 0.0, 100.0)
    layout = errormodel.StateLayout.from_spec(ImuSpec())
    model = measurements.GnssPosition(layout, rec, arm)
    k = 30
    x_true = traj.at(rec.t[k:k + 1])[0]
    q = euler_to_quat(x_true[truth_cols.YAW], x_true[truth_cols.PITCH], x_true[truth_cols.ROLL])
    ins = strapdown.initial_state(x_true[truth_cols.LAT], x_true[truth_cols.LON], x_true[truth_cols.H],
                                  x_true[truth_cols.VEL], q)
    err = np.zeros(layout.n)
    R_N, R_E = earth.radii(x_true[truth_cols.LAT])
    err[errormodel.DLAT] = 8.0 / R_N
    err[errormodel.DLON] = -6.0 / (R_E * np.cos(x_true[truth_cols.LAT]))
    err[errormodel.DH] = 3.0
    err[errormodel.ATT] = [1e-3, -0.5e-3, 0.8e-3]
    strapdown.correct(ins, dphi=-err[errormodel.ATT], dpos=-err[errormodel.POS])
    z, H, R = model.measure(rec.t[k], ins, None, None)
    assert np.max(np.abs(H @ err)) > 5.0
    np.testing.assert_allclose(z, H @ err, atol=1e-4)
    assert R.shape == (3, 3) and model.measure(rec.t[55], ins, None, None) is None
    assert model.measure(rec.t[k] + 0.5, ins, None, None) is None  # no record at that time


def test_a_models_rows_are_its_row_at_each_time():
    """``rows`` (the compiled path's schedule, all update times at once) is ``row`` at each
    time: the record's own outages (invalid entries), the model's outage windows (edges
    included and excluded as ``available`` has them), times between epochs and past the end."""
    from insbench.estimation import errormodel, measurements
    from insbench.sensors.imu_errors import ImuSpec
    spec = aids.GnssSpec(rate_hz=0.5, outages=aids.Outages(windows=((40.0, 60.0),)))
    rec = aids.simulate_gnss(spec, _moving(), np.random.default_rng(0), 0.0, 200.0)
    model = measurements.GnssPosition(errormodel.StateLayout.from_spec(ImuSpec()), rec,
                                      outages=((100.0, 110.0), (150.0, 151.0)))
    t = np.concatenate([np.arange(0.0, 230.0, 1.0), rec.t + 1e-9, [150.0, 151.0, 110.0]])
    want = [model.row(x) for x in t]
    assert np.array_equal(model.rows(t), want)
    assert {-1} < set(want) and model.rows(t).dtype == np.int64
    assert model.row(110.0) >= 0 and model.row(100.0) == model.row(44.0) == -1
    empty = aids.simulate_gnss(spec, _moving(), np.random.default_rng(0), 300.0, 300.0)
    none = measurements.GnssPosition(model.layout, empty)
    assert np.array_equal(none.rows(t), np.full(len(t), -1)) and none.row(1.0) == -1


def _ins_with_errors(traj, t, err_v, err_phi, dt):
    """An INS state at the truth at t with velocity errors err_v [m/s] and attitude errors
    err_phi [rad] (computed minus true), its last gyro increment the true omega_ib dt."""
    from insbench.attitude import euler_to_quat
    from insbench.ins import strapdown
    x = traj.at([t])[0]
    q = euler_to_quat(x[truth_cols.YAW], x[truth_cols.PITCH], x[truth_cols.ROLL])
    ins = strapdown.initial_state(x[truth_cols.LAT], x[truth_cols.LON], x[truth_cols.H],
                                  x[truth_cols.VEL], q)
    C = euler_to_dcm(x[truth_cols.YAW], x[truth_cols.PITCH], x[truth_cols.ROLL])
    w_in = earth.omega_ie_n(x[truth_cols.LAT]) + earth.omega_en_n(x[truth_cols.LAT], x[truth_cols.H],
                                                               x[truth_cols.VEL])
    w_ib = traj.body_rates_at([t])[0] + C.T @ w_in
    ins[strapdown.DTH_P0:strapdown.DTH_P0 + 3] = w_ib * dt
    strapdown.correct(ins, dphi=-np.asarray(err_phi), dv=-np.asarray(err_v))
    return ins


@pytest.mark.parametrize("kind", ["gnss_velocity", "speed_log", "dvl"])
def test_velocity_models_linearise_with_the_lever_arm(kind):
    """Each velocity model's z against an INS with known velocity (0.1 m/s) and attitude
    (1 mrad) errors, the sensor 25 m from the IMU on a rolling, swinging ship, equals H x to
    second order: |phi| |dv| (the body-frame models rotate the velocity error, 1.7e-4 m/s
    here) plus phi^2 v and phi omega_ie l (below 2e-5 m/s); a wrong sign on the attitude
    term is 2 |phi x v| ~ 1e-2 m/s, a lever-arm term left out 1e-3 m/s or more."""
    from insbench.estimation import errormodel, measurements
    from insbench.sensors.imu_errors import ImuSpec
    traj, dt = _moving(), 0.01
    arm = (15.0, -4.0, -20.0)
    rng = np.random.default_rng(0)
    layout = errormodel.StateLayout.from_spec(ImuSpec())
    if kind == "gnss_velocity":
        rec = aids.simulate_gnss(aids.GnssSpec(sigma_white=(0.0, 0.0, 0.0), velocity_sigma=1e-300,
                                               lever_arm=arm), traj, rng, 0.0, 100.0)
        model = measurements.GnssVelocity(layout, rec, arm, dt)
    elif kind == "speed_log":
        rec = aids.simulate_speed_log(aids.SpeedLogSpec(sigma=0.0, lever_arm=arm), traj, rng, 0.0, 100.0)
        model = measurements.SpeedLog(layout, rec, 0.05, arm, dt)
    else:
        rec = aids.simulate_dvl(aids.DvlSpec(sigma=0.0, lever_arm=arm), traj, rng, 0.0, 100.0)
        model = measurements.DvlVelocity(layout, rec, 0.01, arm, dt)
    err = np.zeros(layout.n)
    err[errormodel.VEL] = [0.1, -0.07, 0.04]
    err[errormodel.ATT] = [1e-3, -0.6e-3, 0.9e-3]
    k = 41
    ins = _ins_with_errors(traj, rec.t[k], err[errormodel.VEL], err[errormodel.ATT], dt)
    z, H, R = model.measure(rec.t[k], ins, None, None)
    assert np.max(np.abs(H @ err)) > 0.02 and R.shape == (model.size, model.size)
    second = np.linalg.norm(err[errormodel.ATT]) * np.linalg.norm(err[errormodel.VEL]) * (kind != "gnss_velocity")
    np.testing.assert_allclose(z, H @ err, atol=second + 2e-5)
    # the same INS without errors sees the record exactly: the lever-arm terms agree
    exact = _ins_with_errors(traj, rec.t[k], np.zeros(3), np.zeros(3), dt)
    np.testing.assert_allclose(model.measure(rec.t[k], exact, None, None)[0], 0.0, atol=2e-6)
