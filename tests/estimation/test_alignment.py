"""Alignment: coarse methods, the fine filter's equilibria and consistency, Table 4 rows 1-2."""

import numpy as np
import pytest

from insbench import attitude, units as u
from insbench.analysis import consistency, metrics
from insbench.earth import gravity, OMEGA_IE
from insbench.estimation import alignment, errormodel
from insbench.ins import pipeline
from insbench.runs import run
from insbench.sensors import imu_errors
from insbench.sensors.imu_errors import ImuSpec
from insbench.timing import Timing
from insbench.truth import trajectory
from insbench.truth.ideal_imu import TruthStream
from insbench.truth.motions import after_alignment
from insbench.truth.trajectory import MotionProfile, Trajectory

from conftest import LAT, table4_motions

G = gravity(LAT, 0.0)
SPEC = ImuSpec.from_field_units(gyro_bias_dph=0.0011, arw_dpsh=0.0011, accel_bias_ug=30)
#: biases ten times the paper's spec, noise at the spec: the equilibria stand out of the noise
SPEC10 = ImuSpec.from_field_units(gyro_bias_dph=0.011, arw_dpsh=0.0011, accel_bias_ug=300)


def _streams(runs, seed):
    ss = np.random.SeedSequence(seed).spawn(runs)
    imu = [np.random.default_rng(s.spawn(2)[0]) for s in ss]
    aid = [np.random.default_rng(s.spawn(2)[1]) for s in ss]
    return imu, aid


def _coarse_phi(traj, spec, config, runs=4, seed=0):
    imu, aid = _streams(runs, seed)
    errors = imu_errors.draw(spec, imu)
    batch = pipeline.Batch(traj, errors, imu, 0.01, 100)
    block = int(config.interval / 0.01)
    dtheta, dv, truth = TruthStream(traj, 0.01, block).next(int(config.coarse / 0.01))
    q = run._coarse(batch, dtheta, dv, np.vstack([traj.at([0.0]), truth]), config, aid, block)
    return attitude.attitude_error(q, attitude.euler_to_quat(*truth[-1, [trajectory.YAW, trajectory.PITCH, trajectory.ROLL]])), errors


# ------------------------------------------------------------------ coarse

def test_coarse_analytic_exact_with_perfect_sensors():
    prof = MotionProfile(lat=LAT, heading=37 * u.DEG)
    phi, _ = _coarse_phi(Trajectory(prof), ImuSpec(), alignment.AlignmentConfig())
    assert np.max(np.abs(phi)) < 1e-10


def test_coarse_analytic_error_is_the_linear_equilibrium():
    """phi = A e: phi_N = b_E/g, phi_E = -b_N/g, phi_D = eps_E/(Omega cos L) - tan L b_E/g
    (biases only, heading 0 so body axes are N, E, D); 0.5 % of each value's scale."""
    spec = ImuSpec.from_field_units(gyro_bias_dph=0.011, accel_bias_ug=300)
    phi, errors = _coarse_phi(Trajectory(MotionProfile(lat=LAT)), spec, alignment.AlignmentConfig())
    want = (alignment.coarse_sensitivity(LAT) @ np.hstack([errors.b_a, errors.b_g]).T).T
    assert np.all(np.abs(phi - want) < 0.005 * np.sqrt(np.mean(want**2, axis=0)))


def test_coarse_inertial_exact_reference_moving_ship():
    """Inertial-frame alignment, 10 kn with sea state, exact reference velocity, perfect sensors:
    limited only by the first-order rotation of dv in the alpha sums (1e-6 rad)."""
    prof = table4_motions(LAT)["10kn_sea_state"]
    config = alignment.AlignmentConfig(method="inertial", coarse=600.0, velocity_sigma=1e-9)
    phi, _ = _coarse_phi(Trajectory(prof), ImuSpec(), config)
    assert np.max(np.abs(phi[:, :2])) < 1e-7 and np.max(np.abs(phi[:, 2])) < 1e-6


def test_coarse_inertial_accuracy_with_noisy_reference():
    """With 0.05 m/s reference noise over 600 s: tilt ~ sigma_v / (g T) and heading ~ that over
    Omega T cos L (the turn of gravity in inertial space); both well inside the fine filter's
    prior of 1e-3 and 1e-2 rad."""
    prof = table4_motions(LAT)["10kn_360deg_per_24h"]
    config = alignment.AlignmentConfig(method="inertial", coarse=600.0, velocity_sigma=0.05)
    phi, _ = _coarse_phi(Trajectory(prof), SPEC, config, runs=8)
    assert np.max(np.abs(phi[:, :2])) < 3e-4 and np.max(np.abs(phi[:, 2])) < 1e-2


# ------------------------------------------------------------------ fine: equilibria

@pytest.fixture(scope="module")
def aligned10():
    """30 runs of a 1 h stationary alignment at heading 0 with the SPEC10 errors."""
    config = alignment.AlignmentConfig()
    traj = Trajectory(after_alignment(table4_motions(LAT)["stationary"], config.duration))
    imu, aid = _streams(30, 11)
    errors = imu_errors.draw(SPEC10, imu)
    res = run.align_and_navigate(traj, SPEC10, errors, imu, aid, config,
                                 Timing.for_alignment(config, 0.02, 1.0, 0.0))
    return res, errors, traj, config


def _equilibrium(b_a, b_g):
    """phi_N, phi_E, phi_D at the gyrocompassing equilibrium (body = N, E, D)."""
    return np.stack([b_a[:, 1] / G, -b_a[:, 0] / G,
                     b_g[:, 1] / (OMEGA_IE * np.cos(LAT)) - np.tan(LAT) * b_a[:, 1] / G], axis=1)


def test_fine_alignment_equilibrium_monte_carlo(aligned10):
    """End of fine alignment: tilts within 5 % and the azimuth within 10 % of the equilibrium.

    Tilts per run (5 % of the RMS equilibrium: the filter's residual is 1 %).  The azimuth
    carries the noise-limited gyrocompass error (14 % of the equilibrium's RMS after 1 h,
    from the covariance), so it is checked as the least-squares slope of phi_D on the
    equilibrium over the 30 runs (standard error 0.14 / sqrt(30) = 2.6 %), within 10 %.
    """
    res, errors, _, _ = aligned10
    phi = res.align.phi[:, -1]
    want = _equilibrium(errors.b_a, errors.b_g)
    scale = np.sqrt(np.mean(want**2, axis=0))
    assert np.all(np.abs(phi[:, :2] - want[:, :2]) < 0.05 * scale[:2])
    slope = np.sum(phi[:, 2] * want[:, 2]) / np.sum(want[:, 2] ** 2)
    assert abs(slope - 1) < 0.10


def test_fine_alignment_equilibrium_covariance(aligned10):
    """The same in the covariance: regression coefficients of each attitude error on its
    equilibrium combination are 1 (tilt within 5 %, azimuth 10 %), correlations near 1."""
    _, _, traj, config = aligned10
    layout = errormodel.StateLayout.from_spec(SPEC10)
    seq = alignment.filter_sequence(traj, layout, SPEC10, alignment.initial_covariance(layout, SPEC10, traj, config),
                             config)
    P = seq.P_end
    ia, ig = layout["b_a"].start, layout["b_g"].start
    eq = np.zeros((3, layout.n))
    eq[0, ia + 1] = 1 / G
    eq[1, ia] = -1 / G
    eq[2, ig + 1] = 1 / (OMEGA_IE * np.cos(LAT))
    eq[2, ia + 1] = -np.tan(LAT) / G
    for i, tol, rho_min in ((0, 0.05, 0.999), (1, 0.05, 0.999), (2, 0.10, 0.98)):
        cov_pe = P[errormodel.PHIN + i] @ eq[i]
        var_e = eq[i] @ P @ eq[i]
        assert abs(cov_pe / var_e - 1) < tol, i
        assert cov_pe / np.sqrt(var_e * P[errormodel.PHIN + i, errormodel.PHIN + i]) > rho_min, i


def test_filter_that_estimates_accel_biases_is_pulled_off_the_tilt_equilibrium(aligned10):
    """Why the default filter leaves the accelerometer biases out: with them in, b_N mixes with
    the north and down gyro biases along an unobservable direction (phi_E, b_N, eps_N, eps_D)
    = (-1, g, Omega sin L, Omega cos L), and the east tilt ends 28 % off -b_N/g."""
    _, _, traj, _ = aligned10
    config = alignment.AlignmentConfig(filter_states=None)
    layout = errormodel.StateLayout.from_spec(SPEC10)
    seq = alignment.filter_sequence(traj, layout, SPEC10, alignment.initial_covariance(layout, SPEC10, traj, config),
                             config)
    v = np.zeros(layout.n)
    v[errormodel.PHIE], v[layout["b_a"].start] = 1.0, 1.0 / G
    resid = np.sqrt(v @ seq.P_end @ v) / (SPEC10.accel.bias[0] / G)  # the same on every axis
    assert resid > 0.2


# ------------------------------------------------------------------ fine: consistency

def test_closed_loop_covariance_equals_optimal_filter():
    """Filter modelling every state: the INS-error covariance of the closed loop equals the
    filter's covariance on the navigation block and its cross-covariances (orthogonality of
    the optimal estimate's error), and the prior on the sensor block."""
    config = alignment.AlignmentConfig(filter_states=None, duration=900.0)
    traj = Trajectory(table4_motions(LAT)["stationary"])
    layout = errormodel.StateLayout.from_spec(SPEC)
    P0 = alignment.initial_covariance(layout, SPEC, traj, config)
    seq = alignment.filter_sequence(traj, layout, SPEC, P0, config)
    P_true, P_f, n = seq.P_end, seq.P_f[-1], errormodel.N_NAV
    d = np.sqrt(np.diag(P_f))
    scale = np.outer(d, d) + 1e-300
    assert np.all(np.abs(P_true[:n] - P_f[:n]) <= 1e-6 * scale[:n])
    d0 = np.sqrt(np.diag(P0))
    assert np.all(np.abs(P_true[n:, n:] - P0[n:, n:]) <= 1e-8 * np.outer(d0, d0)[n:, n:])


@pytest.fixture(scope="module")
def consistency_runs():
    """100 runs, 30 min alignment, the filter modelling every error state (consistent design)."""
    config = alignment.AlignmentConfig(filter_states=None, duration=1800.0)
    traj = Trajectory(table4_motions(LAT)["stationary"])
    imu, aid = _streams(100, 5)
    errors = imu_errors.draw(SPEC10, imu)
    return run.align_and_navigate(traj, SPEC10, errors, imu, aid, config,
                                 Timing.for_alignment(config, 0.05, 1.0, 0.0))


def test_nees_attitude(consistency_runs):
    """The verdict's own test (``analysis.consistency``): the attitude NEES every 5 minutes,
    each epoch on its own disjoint group of the 100 runs, Sidak over the epochs for a
    false-alarm rate of 1 % in all."""
    res = consistency_runs
    epochs = np.arange(299, res.align.phi.shape[1], 300)
    level = consistency.sidak(0.01, len(epochs))
    runs = consistency.groups(res.align.phi.shape[0], len(epochs))
    tests = [consistency.anees_test(res.align.phi[g, j], res.seq.P_f[j][errormodel.ATT, errormodel.ATT],
                                    level, f"{j + 1} s", "NEES attitude") for j, g in zip(epochs, runs)]
    assert consistency.verdict(tests, 0.01)["pass"], [t.as_dict() for t in tests]


def test_normalised_innovations(consistency_runs):
    """Innovations of an optimal filter are white, so a run's sum of nu^T S^-1 nu over its J
    updates of m rows is chi2(J m); their mean over the runs against chi2(N J m) / N at 1 %."""
    res = consistency_runs
    nu = res.align.innovation
    nis = np.einsum("rji,jik,rjk->r", nu, np.linalg.inv(res.seq.S), nu)
    test = consistency.mean_chi2_test(nis, nu.shape[1] * nu.shape[2], 0.01, "alignment", "NIS")
    assert test.passed, test


# ------------------------------------------------------------------ Table 4, rows 1 and 2

def _row(name, align="filter", config=alignment.AlignmentConfig()):
    traj = Trajectory(after_alignment(table4_motions(LAT)[name], config.duration))
    res, _ = run.covariance_run(traj, SPEC, config, 86400.0, 10.0, align)
    return res.trms / u.NMI


def test_table4_rows_1_and_2_covariance():
    """Row 2 (navigate at 180 deg) is worse than row 1, both within 10 % of the paper."""
    row1, row2 = _row("stationary"), _row("heading180")
    assert row2 > row1
    assert row1 == pytest.approx(0.95, rel=0.10)
    assert row2 == pytest.approx(1.04, rel=0.10)
    # without the alignment's correlations the difference disappears
    assert _row("heading180", "independent") == pytest.approx(_row("stationary", "independent"),
                                                               rel=0.01)


@pytest.mark.parametrize("name", ["stationary", "heading180"])
def test_table4_monte_carlo_against_covariance(name):
    """240 nonlinear runs, 1 h alignment then 24 h free inertial: ensemble TRMS within 10 % of
    the covariance TRMS.  The run count makes 10 % at least 3 standard errors of the
    Monte-Carlo estimate (checked from the runs themselves): the TRMS^2's coefficient of
    variation is about 1 (0.95-1.02 measured over 200-300 runs, stationary; 0.74-0.80 row 2),
    so 3 s.e. = 1.5 CV / sqrt(runs) is 10 % at 225 runs; 240 is that least count with room
    for the runs' own estimate of the CV (3 s.e.: 9.7 % stationary, 7.5 % row 2).

    A 5 Hz IMU: at rest, and through row 2's turn about the vertical (specific force along
    the rotation axis), the true increments are exact and the strapdown has no coning or
    sculling error at any rate, and each noise is drawn per increment with its PSD, so the
    errors' statistics do not depend on the rate; the strapdown's steps are this test's time."""
    config = alignment.AlignmentConfig()
    runs = 240
    traj = Trajectory(after_alignment(table4_motions(LAT)[name], config.duration))
    imu, aid = _streams(runs, 2026)
    errors = imu_errors.draw(SPEC, imu)
    res = run.align_and_navigate(traj, SPEC, errors, imu, aid, config,
                                 Timing.for_alignment(config, 0.2, 10.0, 86400.0))
    e = res.errors()
    ms = metrics.trms(e["north"], e["east"]) ** 2
    mc = np.sqrt(ms.mean())
    se = 0.5 * ms.std(ddof=1) / ms.mean() / np.sqrt(runs)  # relative s.e. of sqrt(mean)
    assert 0.10 >= 3 * se
    c, _ = run.covariance_run(traj, SPEC, config, 86400.0, 10.0)
    want = c.trms
    assert mc == pytest.approx(want, rel=0.10)
