"""The gravity field's models (``truth.gravity``): the third-order Gauss-Markov process
against its closed-form autocorrelation, the field drawn along a track against the model
(statistics with stated bands), its time scale against the ship's speed, the grid file
and its refusals."""

import numpy as np
import pytest
import scipy.linalg
from scipy import stats

from insbench import earth, units
from insbench.truth import gravity
from insbench.truth.motions import after_alignment
from insbench.truth.trajectory import MotionProfile, Trajectory

LAT = 36.0 * units.DEG


def test_gm3_state_model_has_the_closed_form_autocorrelation():
    """exp(A d) P_inf gives the covariance of y at lag d: it must equal
    exp(-beta d) (1 + beta d + (beta d)^2 / 3), the triple pole's, with y's unit variance
    (the drive's PSD from 3 q / (16 beta^5) = 1), R(D) = 1/2 at the half-value distance D,
    and one exact step keeps the stationary covariance."""
    gm = gravity.GaussMarkov3([1.0, 1.0, 1.0], 20_000.0)
    P = gm.unit_stationary()
    assert P[0, 0] == pytest.approx(1.0, rel=1e-12)
    for d in (0.0, 1_000.0, 20_000.0, 55_000.0):
        assert (scipy.linalg.expm(gm.A * d) @ P)[0, 0] == pytest.approx(gm.autocorrelation(d), abs=1e-12)
    assert gm.autocorrelation(20_000.0) == pytest.approx(0.5, abs=1e-14)
    Phi, Qd = gm.transition(100.0)
    np.testing.assert_allclose(Phi @ P @ Phi.T + Qd, P, atol=1e-14)


def _track(speed_kn, hours=6.0):
    prof = MotionProfile(lat=LAT, lon=127.0 * units.DEG, heading=0.3, speed=speed_kn * units.KNOT)
    return Trajectory(after_alignment(prof, 0.0)), hours * 3600.0


def _field(sigma=(1e-4, 2e-4, 3e-4), corr=10_000.0):
    return gravity.GravityField(random=gravity.GaussMarkov3(sigma, corr))


def test_the_drawn_field_has_the_model_autocorrelation():
    """N = 400 runs of the field along a 10 kn track: at each lag d the sample mean of
    y(0) y(d) / sigma^2 must be within 3.9 of its standard errors of R(d) (two-sided
    1e-4 per check: 4 lags x 3 components stay below 0.2 % of a false failure), its
    standard error sqrt((1 + R^2) / N) for Gaussian pairs; and the lag-0 variance within
    the chi-square band of N degrees of freedom at 1e-4."""
    traj, T = _track(10.0, hours=2.5)
    runs = 400
    field = _field()
    along = gravity.AlongTrack(field, traj, T, [np.random.default_rng([7, r]) for r in range(runs)])
    v = 10.0 * units.KNOT
    lags = np.array([0.0, 2_000.0, 10_000.0, 25_000.0])
    t = 3600.0 + lags / v
    y = np.array([along.at(r, t) for r in range(runs)]) / field.random.sigma  # (runs, lags, 3)
    for c in range(3):
        chi2 = np.sum(y[:, 0, c] ** 2)
        assert stats.chi2.ppf(5e-5, runs) < chi2 < stats.chi2.ppf(1 - 5e-5, runs)
        for k, d in enumerate(lags[1:], start=1):
            R = field.random.autocorrelation(d)
            est = np.mean(y[:, 0, c] * y[:, k, c])
            assert abs(est - R) < 3.9 * np.sqrt((1 + R * R) / runs), (c, d, est, R)


def test_the_field_is_a_function_of_distance_so_its_time_scale_is_one_over_speed():
    """The same draws (the same run's stream) on a track at 5 kn and at 10 kn: the 10 kn
    ship meets at t what the 5 kn ship meets at 2 t, to the track's interpolation
    (rounding): a field taken in time would fail this by the whole field."""
    f = _field()
    slow, T = _track(5.0, hours=8.0)
    fast, _ = _track(10.0, hours=8.0)
    a = gravity.AlongTrack(f, slow, T, [np.random.default_rng(3)])
    b = gravity.AlongTrack(f, fast, T / 2, [np.random.default_rng(3)])
    t = np.linspace(0.0, T / 2, 257)
    np.testing.assert_allclose(b.at(0, t), a.at(0, 2.0 * t), rtol=0, atol=1e-9 * f.random.sigma.max())
    stationary = gravity.AlongTrack(f, _track(0.0)[0], T, [np.random.default_rng(3)])
    s = stationary.at(0, t)
    np.testing.assert_array_equal(s, np.broadcast_to(s[0], s.shape))  # a ship at rest: one value


def _write_grid(path, lats, lons, fn, header=",".join(gravity.GRID_COLUMNS)):
    lines = [header] + [f"{la},{lo},{','.join(str(x) for x in fn(la, lo))}" for la in lats for lo in lons]
    path.write_text("\n".join(lines) + "\n")
    return path


def test_a_grid_is_read_in_its_units_and_is_exact_on_a_plane(tmp_path):
    """Bilinear interpolation reproduces a field linear in latitude and longitude; the
    file's arcsec and mGal come out as -gamma xi, -gamma eta and the anomaly [m/s^2]."""
    def plane(la, lo):
        return (2.0 + 3.0 * la - lo, -1.0 + 0.5 * lo, 10.0 - la)
    path = _write_grid(tmp_path / "g.csv", [35.0, 36.0, 37.5], [126.0, 127.0, 128.0], plane)
    grid = gravity.read_grid(path)
    la, lo = np.array([35.2, 36.9, 37.5]), np.array([126.5, 127.25, 128.0])
    got = grid.at(la * units.DEG, lo * units.DEG)
    xi, eta, dg = plane(la, lo)
    # the bilinear's gamma is the nodes' (it varies by 5e-6 across a degree)
    gamma = earth.gravity(la * units.DEG, 0.0)
    np.testing.assert_allclose(got[:, 2], dg * units.MGAL, rtol=1e-12)
    np.testing.assert_allclose(got[:, 0], -gamma * xi * units.ARCSEC, rtol=2e-5)
    np.testing.assert_allclose(got[:, 1], -gamma * eta * units.ARCSEC, rtol=2e-5)
    assert grid.covers(np.array([36.0]) * units.DEG, np.array([129.0]) * units.DEG).tolist() == [False]


@pytest.mark.parametrize("text, expected", [
    ("lat,lon,xi,eta,dg\n", "line 1: expected the header"),
    ("lat_deg,lon_deg,xi_arcsec,eta_arcsec,anomaly_mgal\n1,2,3\n", "line 2: expected 5 finite numbers"),
    ("lat_deg,lon_deg,xi_arcsec,eta_arcsec,anomaly_mgal\n1,2,nan,0,0\n", "line 2: expected 5 finite numbers"),
    ("lat_deg,lon_deg,xi_arcsec,eta_arcsec,anomaly_mgal\n95,2,0,0,0\n", "line 2: latitude 95"),
    ("lat_deg,lon_deg,xi_arcsec,eta_arcsec,anomaly_mgal\n1,2,500,0,0\n", "beyond 120 arcsec"),
    ("lat_deg,lon_deg,xi_arcsec,eta_arcsec,anomaly_mgal\n1,2,0,0,0\n1,3,0,0,0\n2,2,0,0,0\n",
     "a regular grid of at least 2 x 2 nodes"),
    ("lat_deg,lon_deg,xi_arcsec,eta_arcsec,anomaly_mgal\n1,2,0,0,0\n1,3,0,0,0\n2,2,0,0,0\n2,2,0,0,0\n",
     "given twice"),
])
def test_a_malformed_grid_is_one_line_naming_the_file_and_line(tmp_path, text, expected):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(gravity.GridError) as e:
        gravity.read_grid(path, "gravity.file")
    msg = str(e.value)
    assert expected in msg and "gravity.file" in msg and str(path) in msg and "\n" not in msg
