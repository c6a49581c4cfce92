"""Aided navigation through the filter interface: the alignment's filter carries on with the
simulated GNSS after the alignment, through an outage and its recovery.

Tolerances: the Monte-Carlo RMS of a position error against the filter's own sigma, from
N runs and two axes pooled (2N squared errors of one epoch): the relative standard error of
an RMS from n samples is 1 / sqrt(2 n), 3.2 % for N = 250, so the 10 % asked is 3.2 standard
errors.
"""

import numpy as np
import pytest

from insbench import units as u
from insbench.estimation import alignment, closed_loop, errormodel, filters, measurements
from insbench.ins import strapdown
from insbench.runs import run
from insbench.sensors import aids, imu_errors
from insbench.sensors.imu_errors import ImuSpec
from insbench.timing import Timing
from insbench.truth.motions import after_alignment
from insbench.truth.trajectory import MotionProfile, Trajectory

from conftest import AIDED_CONFIG as CONFIG, aided_runs as _runs, LAT, rms_vs_sigma as _rms_vs_sigma
from user_filters.minimal_filter import MinimalKF

class ToldGnss(measurements.GnssPosition):
    """A noiseless record, with a filter told 1 cm (R must be positive)."""

    @property
    def R(self):
        return np.diag([0.01**2] * 3)


def test_perfect_imu_and_gnss_stay_on_the_truth():
    """Perfect sensors, a noiseless GNSS: 24 h of aided navigation keep the INS within 1 mm of
    the truth (the integrator alone drifts 1e-6 m), the attitude within 1e-9 rad: the filter
    does not pull the INS off."""
    res = _runs(ImuSpec(), aids.GnssSpec(sigma_white=(0.0, 0.0, 0.0)), 24.0, 1, 10.0, 1.0,
                told=ToldGnss)
    e = res.errors()
    assert np.max(e["radial"]) < 1e-3 and np.max(np.abs(e["phi"])) < 1e-9
    assert res.nav_var.shape == (1, 1441, 9)


@pytest.fixture(scope="module")
def outage():
    """250 runs: the paper's section-4 errors (every term estimated), GNSS at 0.2 Hz (3 m
    white per axis), 40 min of navigation with no GNSS from 10 to 30 min."""
    spec = ImuSpec.from_field_units(gyro_bias_dph=0.0011, arw_dpsh=0.0011, accel_bias_ug=30)
    window = (CONFIG.duration + 600.0, CONFIG.duration + 1800.0)
    gnss = aids.GnssSpec(rate_hz=0.2, sigma_white=(3.0, 3.0, 3.0), outages=aids.Outages((window,)))
    return _runs(spec, gnss, 40 / 60, 250, 20.0, 5.0, seed=11, with_covariance=True), window


def test_the_filter_is_honest_through_an_outage_and_its_recovery(outage):
    """Monte-Carlo RMS of the horizontal position error against the filter's own sigma and
    against the closed-loop covariance prediction, within 10 %: before the outage, at its
    end (the error grown by the INS alone), and 10 min after the GNSS is back."""
    (res, cres), (a, b) = outage
    for t in (a - 60.0, b, b + 600.0):
        rms, sigma, predicted = _rms_vs_sigma(res, t, cres)
        assert rms == pytest.approx(sigma, rel=0.10), (t, rms, sigma)
        assert rms == pytest.approx(predicted, rel=0.10), (t, rms, predicted)
    grown = _rms_vs_sigma(res, b)[0]
    before = _rms_vs_sigma(res, a - 60.0)[0]
    assert grown > 3 * before  # the outage matters


def test_the_consistency_verdict_passes_the_honest_filter(outage):
    """The same 250 runs judged by ``insbench check``'s verdict (``studies.check``, alpha = 1 %,
    each test on its own runs): the filter modelling every error passes."""
    from insbench.analysis import consistency
    from insbench.studies import check
    (res, _), _ = outage
    tests = check.from_result(res, ["gnss"], 0.01).tests
    assert consistency.verdict(tests, 0.01)["pass"], [t.as_dict() for t in tests if not t.passed]


def test_a_filter_that_leaves_the_gyro_biases_out_is_caught_by_the_covariance():
    """The same outage, gyro biases of 0.01 deg/h, and a filter that estimates the
    accelerometer biases only: the gyro biases it leaves out grow the error through the
    outage beyond what it believes.  The closed-loop covariance (y, the true errors, beside
    x_hat) still predicts the Monte-Carlo RMS within 10 % (the 3.2-standard-error bound of
    this module), and the filter's own sigma falls short of it by more than a third.
    (An unmodelled accelerometer bias would not do: at rest the filter takes it for a tilt,
    -b/g, which cancels it.)"""
    config = alignment.AlignmentConfig(duration=600.0, coarse=300.0, filter_states=("b_a",))
    spec = ImuSpec.from_field_units(gyro_bias_dph=0.01, arw_dpsh=0.0011, accel_bias_ug=30)
    window = (config.duration + 600.0, config.duration + 1800.0)
    gnss = aids.GnssSpec(rate_hz=0.2, sigma_white=(3.0, 3.0, 3.0), outages=aids.Outages((window,)))
    res, cres = _runs(spec, gnss, 35 / 60, 250, 20.0, 5.0, seed=12, config=config,
                      with_covariance=True)
    rms, sigma, predicted = _rms_vs_sigma(res, window[1] - 60.0, cres)  # the last record inside
    assert rms == pytest.approx(predicted, rel=0.10), (rms, predicted)
    assert sigma < 0.67 * rms, (sigma, rms)


def test_no_gnss_update_inside_the_outage(outage):
    """Inside the window [a, b) the filter only predicts: its position variance grows at every
    record there; at b the GNSS is back and the variance falls."""
    (res, _), (a, b) = outage
    t = res.truth[:, 0]
    inside = (t > a) & (t < b)
    var = res.nav_var[0, :, 0]
    assert inside.sum() == 19 and np.all(np.diff(var[inside]) > 0)
    back = np.flatnonzero(t >= b)[0]
    assert t[back] == b and var[back] < 0.01 * var[back - 1]


def test_an_aided_scenario_runs_from_yaml_through_the_cli(tmp_path, capsys):
    """scenarios/aided/gnss_24h_outage_1h_at_6h.yaml, shortened (2 h of navigation, the
    outage moved to 0.5-1 h, 20 Hz, 3 runs), through ``insbench run --json``: the summary
    names the filter and gives per axis the Monte-Carlo RMS, the filter's sigma and the
    closed-loop covariance's at the end (the filter models every error of this spec, so the
    last two agree within 5 %); the recording is written; the outage reaches the stored
    filter sigma."""
    import json
    import pandas as pd
    import yaml
    from insbench import cli, scenario
    from pathlib import Path
    root = Path(__file__).resolve().parents[2]
    data = yaml.safe_load((root / "scenarios/aided/gnss_24h_outage_1h_at_6h.yaml").read_text())
    data["navigation"]["duration_h"] = 2
    data["imu"]["rate_hz"] = 20
    data["analysis"]["runs"] = 3
    data["aiding"]["gnss"]["outages"]["windows_h"] = [[0.5, 1.0]]
    path = tmp_path / "aided.yaml"
    path.write_text(yaml.safe_dump(data))
    out = tmp_path / "out"
    assert cli.main(["run", str(path), "--out", str(out), "--json", "--quiet", "--workers", "1"]) == 0
    s = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert s["filter"] == {"type": "eskf", "linearisation": "estimate"} and s["runs"] == 3 and s["trms_nmi"]["covariance"] > 0
    for q in ("north", "east"):
        end = s["errors_at_end"][q]
        assert 0.1 < end["filter_sigma_m"] < 10.0 and end["monte_carlo_rms_m"] < 20.0
        assert end["covariance_sigma_m"] == pytest.approx(end["filter_sigma_m"], rel=0.05)
    for q, unit in (("v_N", "mps"), ("v_E", "mps"), ("phi_N", "rad"), ("phi_E", "rad"), ("phi_D", "rad")):
        end = s["errors_at_end"][q]  # every navigation error: Monte-Carlo RMS and covariance
        assert end[f"monte_carlo_rms_{unit}"] > 0 and end[f"covariance_sigma_{unit}"] > 0
        assert end[f"filter_sigma_{unit}"] is None
    assert (out / "recording.rrd").stat().st_size > 0
    env = pd.read_parquet(out / "envelopes.parquet")
    sig = env[env.series == "sigma_north"].set_index("t_h")["rms"]
    last_inside = sig[sig.index < 1.0].iloc[-1]
    assert last_inside > 20 * sig.loc[0.5]  # the position sigma grew through the outage
    assert sig.loc[1.1] < 2 * sig.loc[0.5]  # and came back with the GNSS
    assert scenario.load(path).run_identity() != scenario.load(
        root / "scenarios/aided/gnss_24h_outage_1h_at_6h.yaml").run_identity()


def _short(name, tmp_path, hours=1, rate=20, runs=2, **aid):
    """A shipped aided scenario shortened and with the aid's keys changed, written out."""
    import yaml
    from pathlib import Path
    root = Path(__file__).resolve().parents[2]
    data = yaml.safe_load((root / "scenarios/aided" / name).read_text())
    data["navigation"]["duration_h"] = hours
    data["imu"]["rate_hz"] = rate
    data["analysis"]["runs"] = runs
    for key, changes in aid.items():
        data["aiding"][key].update(changes)
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data))
    return path


def test_a_speed_log_in_a_current_drifts_with_the_current(tmp_path):
    """The log measures speed through water and the filter does not model the 0.5 kn northerly
    set, so on a northerly course the north error grows as -c t: -926 m after 1 h, within 3 %
    (the filter settles in about a minute, 1.6 % of it; the section-4 IMU alone moves the ship
    by under 10 m in an hour of aided navigation), while the filter's own sigma stays metres."""
    import json
    from insbench import cli
    path = _short("speed_log_24h_current.yaml", tmp_path,
                  speed_log={"current_gm_sigma_kn": 0.0, "scale_factor_sigma_ppm": 0.0})
    out = tmp_path / "out"
    assert cli.main(["run", str(path), "--out", str(out), "--quiet", "--workers", "1"]) == 0
    s = json.loads((out / "summary.json").read_text())
    c_north = 0.5 * u.KNOT
    north = s["errors_at_end"]["north"]
    assert north["monte_carlo_rms_m"] == pytest.approx(c_north * 3600.0, rel=0.03)
    assert north["filter_sigma_m"] < 0.05 * north["monte_carlo_rms_m"]


def test_a_dvl_scale_factor_leaves_an_error_proportional_to_the_distance_run():
    """DVL bottom track with a 0.5 % scale factor k (no misalignment, no lever arm, 1 mm/s of
    noise): the filter takes (1 + k) times the ship's speed for the truth, so in 1 h at
    5 kn the along-track error grows by k times the 9.26 km run, per run within 5 % (the
    filter settles in a few minutes; the position error the alignment left, which the DVL
    cannot see, is taken off; the cross-track growth stays under a tenth of it)."""
    traj = Trajectory(after_alignment(MotionProfile(lat=LAT, speed=5 * u.KNOT, heading=0.0),
                                      CONFIG.duration))
    config = alignment.AlignmentConfig(duration=600.0, coarse=300.0, method="inertial",
                                       velocity_sigma=0.05, filter_states=None)
    spec = ImuSpec.from_field_units(gyro_bias_dph=0.0011, arw_dpsh=0.0011, accel_bias_ug=30)
    timing = Timing.for_alignment(config, 0.05, 60.0, 3600.0)
    dvl = aids.DvlSpec(sigma=1e-3, scale_factor_sigma=0.005)
    recs = [aids.simulate_dvl(dvl, traj, np.random.default_rng(30 + i), 600.0, 4200.0) for i in range(3)]
    imu = [np.random.default_rng(i) for i in range(3)]
    aid = [np.random.default_rng(10 + i) for i in range(3)]
    res = run.align_and_navigate(
        traj, spec, imu_errors.draw(spec, imu), imu, aid, config, timing,
        navigation_aids=lambda r, lay: [measurements.DvlVelocity(lay, recs[r], 0.01, dt=0.05)])
    e = res.errors()
    run_m = 5 * u.KNOT * 3600.0
    for r in range(3):
        k = recs[r].scale_factor
        assert abs(k) > 1e-3  # a scale factor that shows
        assert e["north"][r, -1] - e["north"][r, 0] == pytest.approx(k * run_m, rel=0.05)
        assert abs(e["east"][r, -1] - e["east"][r, 0]) < 0.1 * abs(k) * run_m


def _velocity_aided(aid, runs, seed, hours=40 / 60, window_min=(10, 20)):
    """The section-4 IMU on a ship at 10 kn on 040 deg, aligned underway (inertial coarse,
    0.05 m/s reference), then aided by a speed log (0.05 m/s white) or a DVL (0.01 m/s white
    per axis) at 1 Hz with no measurement inside ``window_min`` [min of navigation]; the filter
    is told the true noise: a consistent filter.  Returns (RunResult, closed-loop covariance,
    window [s])."""
    config = alignment.AlignmentConfig(duration=600.0, coarse=300.0, method="inertial",
                                       velocity_sigma=0.05, filter_states=None)
    spec = ImuSpec.from_field_units(gyro_bias_dph=0.0011, arw_dpsh=0.0011, accel_bias_ug=30)
    traj = Trajectory(after_alignment(MotionProfile(lat=LAT, speed=10 * u.KNOT, heading=40 * u.DEG),
                                      config.duration))
    window = (config.duration + 60.0 * window_min[0], config.duration + 60.0 * window_min[1])
    gap = aids.Outages((window,))
    timing = Timing.for_alignment(config, 0.05, 60.0, hours * 3600.0)
    t0, t1 = config.duration, config.duration + hours * 3600.0
    ss = np.random.SeedSequence(seed).spawn(runs)
    imu = [np.random.default_rng(s.spawn(3)[0]) for s in ss]
    aid_rngs = [np.random.default_rng(s.spawn(3)[1]) for s in ss]
    if aid == "speed_log":
        spec_a = aids.SpeedLogSpec(sigma=0.05, outages=gap)
        at = aids.truth_at_epochs(spec_a.rate_hz, traj, t0, t1)
        recs = [aids.simulate_speed_log(spec_a, traj, np.random.default_rng(s.spawn(3)[2]), t0, t1, at)
                for s in ss]

        def model(lay, rec):
            return measurements.SpeedLog(lay, rec, 0.05, dt=timing.dt)
    else:
        spec_a = aids.DvlSpec(sigma=0.01, outages=gap)
        at = aids.truth_at_epochs(spec_a.rate_hz, traj, t0, t1)
        recs = [aids.simulate_dvl(spec_a, traj, np.random.default_rng(s.spawn(3)[2]), t0, t1, at)
                for s in ss]

        def model(lay, rec):
            return measurements.DvlVelocity(lay, rec, 0.01, dt=timing.dt)
    res = run.align_and_navigate(traj, spec, imu_errors.draw(spec, imu), imu, aid_rngs, config, timing,
                                 navigation_aids=lambda r, lay: [model(lay, recs[r])])
    cres = closed_loop.aided_navigation(traj, errormodel.StateLayout.from_spec(spec), spec, res.seq,
                                        timing, 1.0, [model(res.seq.layout_f, recs[0])],
                                        strapdown.HOLD)
    return res, cres, window


@pytest.mark.parametrize("aid", ["speed_log", "dvl"])
def test_a_velocity_aided_filter_is_honest_through_an_outage_and_its_recovery(aid):
    """Speed log or DVL aiding with a consistent filter (every IMU error estimated, the aid's
    noise told right), 250 runs: the Monte-Carlo RMS of the horizontal position error equals
    the filter's own sigma and the closed-loop covariance's within 10 % (3.2 standard errors
    of an RMS of 2 x 250 squared errors) before the outage, at its end and 10 min after.
    A velocity aid does not observe position, so the error keeps growing: the check is on
    a growing error, not on a settled one."""
    from insbench.analysis import consistency
    from insbench.studies import check
    res, cres, (a, b) = _velocity_aided(aid, 250, seed=40 if aid == "dvl" else 41)
    for t in (a - 60.0, b, b + 600.0):
        rms, sigma, predicted = _rms_vs_sigma(res, t, cres)
        assert rms == pytest.approx(sigma, rel=0.10), (t, rms, sigma)
        assert rms == pytest.approx(predicted, rel=0.10), (t, rms, predicted)
    # and the consistency verdict (alpha = 1 %, each test on its own runs) passes it
    tests = check.from_result(res, [aid], 0.01).tests
    assert consistency.verdict(tests, 0.01)["pass"], [t.as_dict() for t in tests if not t.passed]


def test_the_position_error_after_a_1_h_gnss_outage_that_follows_6_h_of_aiding():
    """GNSS at 1 Hz (1.5 m) for 6 h of navigation, then none for 1 h (the section-4 IMU at
    rest, 5 Hz, 225 runs): at the end of the outage the Monte-Carlo RMS of the horizontal
    position error agrees with the closed-loop covariance's prediction within 10 %, and with
    the filter's own sigma; the outage grows the error more than 50 times.  The run count:
    the RMS of 2N independent zero-mean Gaussian errors (north and east of N runs) has the
    relative standard error 1 / sqrt(4 N), and 225 runs is the least that makes 10 % three
    standard errors."""
    spec = ImuSpec.from_field_units(gyro_bias_dph=0.0011, arw_dpsh=0.0011, accel_bias_ug=30)
    window = (CONFIG.duration + 6 * 3600.0, CONFIG.duration + 7 * 3600.0)
    gnss = aids.GnssSpec(rate_hz=1.0, sigma_white=(1.5, 1.5, 1.5), outages=aids.Outages((window,)))
    res, cres = _runs(spec, gnss, 7.0, 225, 5.0, 1.0, seed=42, with_covariance=True)
    rms, sigma, predicted = _rms_vs_sigma(res, window[1] - 60.0, cres)  # the last record inside
    assert rms == pytest.approx(predicted, rel=0.10), (rms, predicted)
    assert rms == pytest.approx(sigma, rel=0.10), (rms, sigma)
    assert rms > 50 * _rms_vs_sigma(res, window[0] - 60.0)[0]


class _KeepsS(MinimalKF):
    """The minimal user filter keeping its innovation covariance (``NavigationFilter.S``)."""

    factor = 1.0

    def update(self, z, H, R):
        self._S = H @ self._P @ H.T + R
        return super().update(z, H, R)

    @property
    def S(self):
        return self.factor * self._S


class _ClaimsFourTimesS(_KeepsS):
    factor = 4.0


def test_the_nis_is_the_filters_own_innovation_covariance_where_it_gives_one():
    """A driven filter that gives S: the runner's NIS uses it, and computes H P H^T + R from
    its P only for a filter that does not.  The same runs three times (the minimal filter
    without S; the same keeping its S, whose NIS must agree to round-off; and one claiming
    4 S, whose NIS must be a quarter of it exactly) -- the states are the same bit for bit."""
    spec = ImuSpec.from_field_units(gyro_bias_dph=0.0011, arw_dpsh=0.0011, accel_bias_ug=30)
    gnss = aids.GnssSpec(rate_hz=0.2, sigma_white=(3.0, 3.0, 3.0))
    plain, keeps, claims = (_runs(spec, gnss, 10 / 60, 2, 20.0, 5.0, seed=3, factory=f)
                            for f in (MinimalKF, _KeepsS, _ClaimsFourTimesS))
    assert filters.gives_S(_KeepsS(*_layout_args())) and not filters.gives_S(MinimalKF(*_layout_args()))
    np.testing.assert_array_equal(plain.nav, keeps.nav)
    np.testing.assert_array_equal(keeps.nav, claims.nav)
    have = np.isfinite(plain.nav_nis)
    assert have.sum() >= 2 * 10 and np.array_equal(have, np.isfinite(keeps.nav_nis))
    np.testing.assert_allclose(keeps.nav_nis[have], plain.nav_nis[have], rtol=1e-9)
    np.testing.assert_allclose(claims.nav_nis[have], keeps.nav_nis[have] / 4.0, rtol=1e-12)


def _layout_args():
    layout = errormodel.StateLayout.from_spec(ImuSpec())
    return layout, np.eye(layout.n), np.ones(layout.n, dtype=bool)
