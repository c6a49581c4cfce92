"""The navigation filters behind the one interface: the total-state EKF and a third party's
UKF (``examples/filters/ukf.py``) against the ES-KF on the same runs, a user's filter by
its name through the command line, and mis-tuning judged by the closed-loop covariance.

Tolerances: the relative standard error of an RMS from n independent squared errors is
1 / sqrt(2 n) (Gaussian errors); with north and east pooled over N runs, n = 2 N.
"""

import json
from pathlib import Path

import numpy as np
import pytest

from insbench import attitude, cli
from insbench.estimation import ekf, errormodel, filters
from insbench.ins import strapdown
from insbench.runs import filter_choice
from insbench.sensors import aids
from insbench.sensors.imu_errors import ImuSpec

from conftest import AIDED_CONFIG as CONFIG, aided_runs as _runs, rms_vs_sigma as _rms_vs_sigma

ROOT = Path(__file__).resolve().parents[2]
UKF = "examples/filters/ukf.py:NavigationUKF"
SPEC = ImuSpec.from_field_units(gyro_bias_dph=0.0011, arw_dpsh=0.0011, accel_bias_ug=30)


def test_the_ekf_error_map_is_the_phi_angle_of_an_euler_change():
    """G's attitude block: the phi-angle (INS against truth) of Euler angles off by a small d
    is -C_bn E_b d to first order: the residual is below 2 |d|^2 (|d| ~ 1e-4: 2e-8 rad, where
    a wrong sign or axis leaves 1e-4), at attitudes a ship can have; the bias blocks enter as
    minus (b - b_hat = -delta)."""
    rng = np.random.default_rng(3)
    layout = errormodel.StateLayout.from_spec(SPEC)
    for _ in range(20):
        roll, pitch, yaw = rng.uniform(-0.5, 0.5), rng.uniform(-0.3, 0.3), rng.uniform(-3, 3)
        d = 1e-4 * rng.standard_normal(3)
        x = strapdown.initial_state(0.6, 0.0, 0.0, np.zeros(3), attitude.euler_to_quat(yaw, pitch, roll))
        G = ekf.error_map(layout, x)
        q_est = attitude.euler_to_quat(yaw + d[2], pitch + d[1], roll + d[0])
        phi = attitude.attitude_error(q_est, x[strapdown.Q])
        assert np.max(np.abs(phi - G[errormodel.ATT, errormodel.ATT] @ d)) < 2 * np.sum(d**2)
        np.testing.assert_array_equal(G[layout["b_g"], layout["b_g"]], -np.eye(3))


@pytest.fixture(scope="module")
def small_errors():
    """The section-4 IMU, GNSS at 0.2 Hz with no GNSS from 10 to 20 min of navigation: the
    ES-KF (compiled), the EKF and the UKF on the same runs (same seeds: the same IMU and GNSS
    data run by run)."""
    window = (CONFIG.duration + 600.0, CONFIG.duration + 1200.0)
    gnss = aids.GnssSpec(rate_hz=0.2, sigma_white=(3.0, 3.0, 3.0), outages=aids.Outages((window,)))
    out = {name: _runs(SPEC, gnss, 0.5, runs, 20.0, 5.0, seed=31, factory=fac)
           for name, fac, runs in (("eskf_truth", filters.TruthLinearisedKF, 40),
                                   ("eskf", filters.ErrorStateKF, 40), ("ekf", ekf.TotalStateEKF, 40),
                                   ("ukf", filter_choice.factory(str(ROOT / UKF)), 12))}
    return out, window


@pytest.mark.parametrize("name", ["eskf", "ekf", "ukf"])
def test_the_filters_give_the_truth_linearised_errors_on_small_errors(small_errors, name):
    """In the linear regime the four filters are the same estimator: on the same runs the
    horizontal RMS at the end of the outage and 10 min after differs from the
    truth-linearised ES-KF's by less than a tenth of its Monte-Carlo standard error
    (1 / sqrt(4 N) of it), each run's error by less than 5 % of the RMS; their own sigma
    agrees with its within 2 %.  (``eskf_truth``'s model is taken along the truth, the
    realizable ES-KF's and the EKF's at their estimate, the UKF's through its sigma points:
    they differ at second order in the errors.)  The realizable ES-KF differs from it only
    where its model is evaluated, F(INS) - F(truth) ~ F' (x_true - x_INS): of relative order of
    the errors themselves (tilt 1e-5 rad, velocity 1e-3 m/s against g and Omega R: 1e-5 to
    1e-4), so its runs must agree 100 times closer than the bound: each run within 0.05 % of
    the RMS, its sigma within 0.02 %."""
    res, (a, b) = small_errors
    other = res[name]
    n = other.nav.shape[0]
    base = res["eskf_truth"]
    close = 0.01 if name == "eskf" else 1.0
    for t in (b, b + 600.0):
        k = int(np.argmin(np.abs(base.truth[:, 0] - t)))
        e0, e1 = base.errors(), other.errors()
        rms0 = np.sqrt(np.mean([e0[q][:n, k] ** 2 for q in ("north", "east")]))
        rms1 = np.sqrt(np.mean([e1[q][:n, k] ** 2 for q in ("north", "east")]))
        assert abs(rms1 - rms0) < 0.1 * rms0 / np.sqrt(4 * n), (t, rms0, rms1)
        for q in ("north", "east"):
            assert np.max(np.abs(e1[q][:, k] - e0[q][:n, k])) < close * 0.05 * rms0, (t, q)
        s0, s1 = _rms_vs_sigma(base, t)[1], _rms_vs_sigma(other, t)[1]
        assert s1 == pytest.approx(s0, rel=close * 0.02)


@pytest.mark.parametrize("q_scale, r_scale", [(1.0, 4.0), (0.25, 4.0)])
def test_a_mistuned_filter_is_judged_by_the_covariance(q_scale, r_scale):
    """A filter told r_scale times the GNSS noise variance and q_scale times the process
    noise (``filters.Tuning``): the closed-loop covariance (its gains, the truth's noise)
    predicts the Monte-Carlo RMS within 10 % (250 runs: 3.2 standard errors) before an
    outage, at its end and after it.  Told 4 R and the right Q, the filter believes more than
    1.5 times the error it has (measured: 1.65 to 1.9 times)."""
    window = (CONFIG.duration + 600.0, CONFIG.duration + 1200.0)
    gnss = aids.GnssSpec(rate_hz=0.2, sigma_white=(3.0, 3.0, 3.0), outages=aids.Outages((window,)))
    tuning = filters.Tuning(process_noise_scale=q_scale, measurement_noise_scale=r_scale)
    res, cres = _runs(SPEC, gnss, 0.5, 250, 20.0, 5.0, seed=32, with_covariance=True, tuning=tuning)
    for t in (window[0] - 60.0, window[1], window[1] + 300.0):
        rms, sigma, predicted = _rms_vs_sigma(res, t, cres)
        assert rms == pytest.approx(predicted, rel=0.10), (t, rms, predicted)
        if q_scale == 1.0:
            assert sigma > 1.5 * rms, (t, sigma, rms)


def _short_heading_study(tmp_path, runs):
    import yaml
    data = yaml.safe_load((ROOT / "scenarios/aided/filters_heading_10deg.yaml").read_text())
    data["navigation"]["duration_h"] = 0.1
    data["imu"]["rate_hz"] = 20
    data["analysis"]["runs"] = runs
    path = tmp_path / "heading.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def test_a_10_deg_heading_error_through_insbench_compare(tmp_path, capsys, monkeypatch):
    """scenarios/aided/filters_heading_10deg.yaml (navigation shortened to 6 min, 20 Hz, 12
    runs) through ``insbench compare`` with the realizable ES-KF, the truth-linearised one,
    the EKF and the UKF from its own file.  What the physics supports: every filter brings the
    10 deg error down by more than 100 times by the end of the 30 min alignment, and there its
    heading RMS is the linear covariance's sigma within 3 standard errors of an RMS of 12 runs
    (61 %), the tilt within the same; in the first minute, while the heading error is degrees,
    the filters that linearise at their estimate (ES-KF, EKF: the same first-order model,
    differently parametrised) agree with each other more closely than with the
    truth-linearised one, which knows the true attitude (measured at 60 s: 2.32, 2.30 and 2.16
    deg RMS); the table names each filter and holds every column."""
    monkeypatch.chdir(ROOT)
    path = _short_heading_study(tmp_path, 12)
    out = tmp_path / "cmp"
    assert cli.main(["compare", str(path), "--filters", f"eskf,eskf_truth,ekf,{UKF}", "--out", str(out),
                     "--quiet", "--json", "--workers", "1"]) == 0
    table = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert [r["filter"] for r in table["filters"]] == ["eskf", "eskf_truth", "ekf", UKF]
    early = {r["filter"]: r["heading_rms_deg_at_60s"] for r in table["filters"]}
    assert abs(early["eskf"] - early["ekf"]) < abs(early["eskf"] - early["eskf_truth"]), early
    c = table["covariance"]
    band = 3.0 / np.sqrt(2 * 12)
    for r in table["filters"]:
        assert r["runs"] == 12
        assert r["alignment_heading_rms_deg"] < 0.01 * 10.0, r
        assert r["alignment_heading_rms_deg"] == pytest.approx(c["alignment_heading_sigma_deg"], rel=band), r
        assert r["alignment_tilt_rms_deg"] == pytest.approx(c["alignment_tilt_sigma_deg"], rel=band), r
        assert r["heading_rms_deg_at_60s"] > r["heading_rms_deg_at_300s"] > r["alignment_heading_rms_deg"]
    assert (out / "compare.md").read_text().count("\n| ") == 5


def test_a_user_filter_runs_through_the_cli_by_its_module_name(tmp_path, capsys, monkeypatch):
    """tests/user_filters/minimal_filter.py, named "minimal_filter:MinimalKF" from its own
    directory, runs the shortened heading study through ``insbench run --filter`` with no
    change to insbench; it does the ES-KF's arithmetic (numpy instead of the compiled path),
    so every run's errors equal the built-in truth-linearised ES-KF's (``eskf_truth``: a filter
    that implements predict alone is handed the truth's model) on the same runs to 1e-6 m."""
    import pandas as pd
    path = _short_heading_study(tmp_path, 2)
    monkeypatch.chdir(ROOT / "tests/user_filters")
    results = {}
    for name in ("eskf_truth", "minimal_filter:MinimalKF"):
        out = tmp_path / name.replace(":", "_")
        assert cli.main(["run", str(path), "--filter", name, "--out", str(out), "--quiet",
                         "--json", "--workers", "1", "--no-recording"]) == 0
        s = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
        # a filter that implements predict alone is handed the truth's model: said so
        assert s["filter"] == {"type": name, "linearisation": "truth"}
        results[name] = pd.read_parquet(out / "runs.parquet")
    np.testing.assert_allclose(results["minimal_filter:MinimalKF"]["final_radial_m"],
                               results["eskf_truth"]["final_radial_m"], rtol=0, atol=1e-6)


@pytest.mark.parametrize("name, says", [
    ("nope_module:Nope", "cannot import 'nope_module'"),
    ("minimal_filter:Missing", "has no 'Missing'"),
    ("minimal_filter:NotAFilter", "is not an insbench.estimation.filters.NavigationFilter"),
    ("missing.py:X", "no such file"),
    ("not a name", "expected eskf, eskf_truth, ekf, module:Class or file.py:Class")])
def test_a_filter_that_does_not_resolve_is_one_line_and_exit_2(tmp_path, capsys, monkeypatch, name, says):
    path = _short_heading_study(tmp_path, 1)
    monkeypatch.chdir(ROOT / "tests/user_filters")
    code = cli.main(["run", str(path), "--filter", name, "--out", str(tmp_path / "o"), "--quiet"])
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("insbench run: error: --filter") and says in err[0], err
    assert not (tmp_path / "o").exists()
