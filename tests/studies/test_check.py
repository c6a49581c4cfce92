"""The consistency verdict on insbench's own navigation filter: calibrated on a correct filter,
and with the power to catch the mistunings of the issue.

The study: the section-4 IMU at rest, a 10 min alignment, 30 min aided by GNSS at 0.2 Hz
(3 m) with no GNSS from 10 to 20 min, 10 Hz, 40 runs, alpha = 5 %; the verdict's tests
(``studies.check``) on disjoint run groups (``analysis.consistency``).  Calibration: over 200
independent studies (disjoint runs) of the correct ES-KF, the false-fail rate must lie in
the binomial 99 % band around alpha (3 .. 19 of 200).  Power: with the process noise x0.25,
the measurement noise x4, or the accelerometer bias left out of the filter's model, at
least 95 % of 40 studies fail.
"""

from collections import Counter
from types import SimpleNamespace

import pytest
from scipy import stats

from insbench.analysis import consistency
from insbench.estimation import alignment, filters
from insbench.studies import check
from insbench.sensors import aids
from insbench.sensors.imu_errors import ImuSpec

from conftest import aided_runs as _runs

ALPHA, RUNS, BATCH = 0.05, 40, 20  # studies per simulated batch (800 runs at once)
SPEC = ImuSpec.from_field_units(gyro_bias_dph=0.0011, arw_dpsh=0.0011, accel_bias_ug=30)


def _fails(studies, seed, tuning=filters.Tuning(), states=None):
    """How many of ``studies`` independent studies fail, the tests of the last one, and per
    diagnostic (phase, statistic) how many studies have it outside its band."""
    config = alignment.AlignmentConfig(duration=600.0, coarse=300.0, filter_states=states)
    window = (config.duration + 600.0, config.duration + 1200.0)
    gnss = aids.GnssSpec(rate_hz=0.2, sigma_white=(3.0, 3.0, 3.0), outages=aids.Outages((window,)))
    fails, tests, outside = 0, None, Counter()
    for b in range(0, studies, BATCH):
        n = min(BATCH, studies - b)
        res = _runs(SPEC, gnss, 0.5, n * RUNS, 10.0, 5.0, seed=seed + b, tuning=tuning, config=config)
        for s in range(n):
            sl = slice(s * RUNS, (s + 1) * RUNS)
            sub = type(res)(truth=res.truth, nav=res.nav[sl], seq=res.seq, align=res.align,
                            nav_nis=res.nav_nis[sl], nav_nun=res.nav_nun[sl], nav_P=res.nav_P[sl],
                            nav_x=res.nav_x[sl], nav_comp=res.nav_comp[sl],
                            judged_blocks=res.judged_blocks)
            errors = SimpleNamespace(b_g=res.imu_errors.b_g[sl], b_a=res.imu_errors.b_a[sl])
            judged = check.from_result(sub, ["gnss"], ALPHA, errors)
            tests = judged.tests
            fails += not consistency.verdict(tests, ALPHA)["pass"]
            outside.update({(d.phase, d.statistic): not d.passed for d in judged.diagnostics})
    return fails, tests, outside


def test_a_correct_filter_fails_at_the_stated_rate():
    """The verdict's false-fail rate over 200 studies in the binomial 99 % band around alpha;
    and each diagnostic (at alpha on its own, on all runs), outside its band in a number of
    the 200 studies inside Binomial(200, alpha)'s band at 1 % for all D of them (Sidak over D):
    a diagnostic with a wrong distribution (a dof, a band, a sub-state's marginal) shows."""
    fails, tests, outside = _fails(200, seed=1000)
    lo, hi = stats.binom(200, ALPHA).ppf(0.005), stats.binom(200, ALPHA).isf(0.005)
    assert lo <= fails <= hi, (fails, lo, hi)
    level = consistency.sidak(0.01, len(outside))
    lo, hi = stats.binom(200, ALPHA).ppf(level / 2), stats.binom(200, ALPHA).isf(level / 2)
    assert len(outside) == 26 and all(lo <= n <= hi for n in outside.values()), (outside, lo, hi)
    assert [t.phase for t in tests] == ["alignment", "aided", "aided", "aided", "outage 1",
                                        "recovery 1", "recovery 1", "end"]


#: where each mistuning shows in the diagnostics (all runs, each at alpha): the sub-states
#: it must put outside their bands in >= 95 % of studies, and those it leaves consistent.
#: Q x 0.25: the filter's velocity sigma is too small while aided and during the outage;
#: R x 4: its position (and velocity) sigma too large while aided, the attitude untouched;
#: b_a left out: its tilt sigma ignores the -b_a / g the bias leaves, at every phase, and
#: its gyro-bias states are not disturbed.
LOCATED = {
    "Q x 0.25": ([("aided", "NEES velocity"), ("outage 1", "NEES velocity"),
                  ("end", "coverage 1 sigma")], []),
    "R x 4": ([("alignment", "NEES position"), ("aided", "NEES position")],
              [(p, "NEES attitude") for p in ("alignment", "aided", "outage 1", "recovery 1")]),
    "accelerometer bias left out": (
        [(p, "NEES attitude") for p in ("alignment", "aided", "outage 1", "recovery 1")],
        [(p, "NEES b_g") for p in ("alignment", "aided", "outage 1", "recovery 1")]),
}


@pytest.mark.parametrize("case", ["Q x 0.25", "R x 4", "accelerometer bias left out"])
def test_a_mistuned_filter_fails_nearly_every_study(case):
    """At least 95 % of 40 studies fail; the diagnostics point at the sub-state the mistuning
    hurts (``LOCATED``): it is outside its band in >= 38 of 40 studies, while the sub-states
    it leaves alone stay inside the binomial 99 % upper bound of the false-alarm rate."""
    kw = {"Q x 0.25": dict(tuning=filters.Tuning(process_noise_scale=0.25)),
          "R x 4": dict(tuning=filters.Tuning(measurement_noise_scale=4.0)),
          "accelerometer bias left out": dict(states=("b_g",))}[case]
    fails, _, outside = _fails(40, seed=2000, **kw)
    assert fails >= 38, (case, fails)
    hurt, spared = LOCATED[case]
    chance = stats.binom(40, ALPHA).isf(0.01)
    assert all(outside[d] >= 38 for d in hurt), (case, {d: outside[d] for d in hurt})
    assert all(outside[d] <= chance for d in spared), (case, {d: outside[d] for d in spared}, chance)


def test_insbench_check_through_the_command_line(tmp_path, capsys):
    """``insbench check`` on scenarios/aided/check_gnss_outage.yaml (40 runs): the JSON
    document the issue names, exit 0 for the correct ES-KF; told 4 R (a ``filter:`` section)
    the same study fails, exit 1, and the failing test is named; a scenario without aids,
    or an alpha out of range, is one line and exit 2."""
    import json
    import yaml
    from pathlib import Path
    from insbench import cli
    root = Path(__file__).resolve().parents[2]
    path = root / "scenarios/aided/check_gnss_outage.yaml"
    code = cli.main(["check", str(path), "--runs", "40", "--low-power", "--alpha", "0.01", "--json", "--quiet",
                     "--out", str(tmp_path / "a"), "--workers", "1"])
    doc = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert code == 0 and doc["pass"] and doc["alpha"] == 0.01
    (study,) = doc["studies"]
    assert (study["scenario"], study["filter"], study["runs"], study["pass"]) == (
        "check_gnss_outage", "eskf", 40, True)
    assert study["results"] == str(tmp_path / "a" / "check_gnss_outage_eskf")
    assert {"phase", "statistic", "value", "low", "high", "pass", "power"} <= set(study["tests"][0])
    assert all(0.0 < t["power"] <= 1.0 for t in study["tests"])  # at its 40 runs, below the sizing
    assert {"NEES position", "NEES b_a", "whiteness gnss lag 3", "coverage 3 sigma"} <= {
        d["statistic"] for d in study["diagnostics"]}
    _recorded_nees_is_the_diagnostics(tmp_path / "a" / "check_gnss_outage_eskf", path, study)
    _the_verdict_is_the_judgement_and_the_envelopes(tmp_path / "a" / "check_gnss_outage_eskf", path, study)
    _the_bias_series_are_the_checks_errors_and_honest(tmp_path / "a" / "check_gnss_outage_eskf", path)
    data = yaml.safe_load(path.read_text())
    data["filter"] = {"type": "eskf", "measurement_noise_scale": 4.0}
    bad = tmp_path / "told_4R.yaml"
    bad.write_text(yaml.safe_dump(data))
    code = cli.main(["check", str(bad), "--runs", "40", "--low-power", "--quiet", "--out", str(tmp_path / "b"),
                     "--workers", "1", "--no-recording"])
    text = capsys.readouterr().out
    assert code == 1 and "FAIL" in text and "NIS gnss" in text
    assert text.strip().splitlines()[-1] == f"results in {tmp_path / 'b' / 'check_gnss_outage_eskf'}/"
    assert "diagnostics" in text and "NEES position" in text  # the told R inflates its sigma
    with _exit2() as e:
        e.code = cli.main(["check", str(path), "--alpha", "0.7", "--out", str(tmp_path / "c")])
    err = capsys.readouterr().err.strip().splitlines()
    assert e.code == 2 and len(err) == 1 and "--alpha" in err[0], err
    with _exit2() as e:
        e.code = cli.main(["check", str(path), "--runs", "15", "--out", str(tmp_path / "d"), "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()  # before any run: its 8 tests, from its schedule
    assert e.code == 2 and len(err) == 1 and "has 8 tests" in err[0] and "needs at least 16 runs" in err[0], err
    assert not (tmp_path / "d").exists()
    # 64 runs, the scenario's own: enough for 2 a test, not for the power of each
    from insbench import scenario
    need = check.runs_for_power(scenario.load(path), 0.01)
    with _exit2() as e:
        e.code = cli.main(["check", str(path), "--runs", "64", "--out", str(tmp_path / "e"), "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert e.code == 2 and len(err) == 1 and f"its tests need {need} runs for a power of 0.8" in err[0], err
    assert "--low-power" in err[0] and not (tmp_path / "e").exists()


def test_a_study_without_aids_is_judged_on_its_alignment(tmp_path, capsys):
    """The check scenario without its aids: the fine alignment that models every error (gyro
    and accelerometer biases) passes its two tests (NEES of navigation and bias errors,
    coverage) at the end of the alignment; the same alignment with the accelerometer bias
    left out of its filter (the paper's Table 4 alignment estimates the gyro biases only)
    fails them: its tilt sigma ignores the -b/g the bias leaves."""
    import json
    import yaml
    from pathlib import Path
    from insbench import cli
    root = Path(__file__).resolve().parents[2]
    data = yaml.safe_load((root / "scenarios/aided/check_gnss_outage.yaml").read_text())
    del data["aiding"]
    for states, ok in ((["b_g", "b_a"], True), (["b_g"], False)):
        data["alignment"]["filter_states"] = states
        path = tmp_path / f"free_{len(states)}.yaml"
        path.write_text(yaml.safe_dump(data))
        code = cli.main(["check", str(path), "--runs", "40", "--low-power", "--json", "--quiet",
                         "--out", str(tmp_path / f"o{len(states)}"), "--workers", "1"])
        doc = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
        (study,) = doc["studies"]
        assert [t["phase"] for t in study["tests"]] == ["alignment", "alignment"]
        assert code == (0 if ok else 1) and study["pass"] is ok, study
        # the verdict says why: the scenario's IMU has accelerometer biases its filter leaves out
        v = json.loads((Path(study["results"]) / "summary.json").read_text())["verdict"]
        assert v["check"]["pass"] is ok and v["navigation"] == "free inertial after the alignment"
        told = [n for n in v["notes"] if n.startswith("the filter does not estimate b_a: its tilt sigma")]
        assert len(told) == (0 if ok else 1) == len(v["notes"]), v["notes"]
        assert all(n in _recorded_text(study["outputs"]["recording"], "/verdict") for n in v["notes"])


def _recorded_text(rrd, entity):
    """The text of a static TextDocument of a recording, read back with rerun's reader."""
    import rerun as rr
    for ch in rr.chunk.RrdReader(str(rrd)).stream():
        if ch.entity_path == entity:
            return ch.to_record_batch().column("TextDocument:text").to_pylist()[0][0]
    raise AssertionError(f"no {entity} in {rrd}")


def _the_verdict_is_the_judgement_and_the_envelopes(out, path, study):
    """The study's verdict (``summary.json`` and the recording's ``verdict`` panel, which
    ``check`` writes): per phase, pass exactly where every test of that phase passed, in
    the tests' order; the headline numbers recomputed here from the tables on disk: the
    outage peak the largest sqrt(rms_N^2 + rms_E^2) of ``envelopes.parquet`` inside the
    scenario file's own outage window (its epochs), the end that of the last epoch, the
    filter's and the covariance's sigma at that epoch from the same envelopes and
    ``covariance.parquet``; ``insbench record`` rebuilds the recording with the same judgement."""
    import json
    import numpy as np
    import pandas as pd
    import yaml
    v = json.loads((out / "summary.json").read_text())["verdict"]
    assert (v["scenario"], v["filter"], v["runs"], v["seed"]) == (
        "check_gnss_outage", {"type": "eskf", "linearisation": "estimate"}, 40, 23)
    phases = list(dict.fromkeys(t["phase"] for t in study["tests"]))
    assert [p["phase"] for p in v["check"]["phases"]] == phases
    for p in v["check"]["phases"]:
        tests = [t for t in study["tests"] if t["phase"] == p["phase"]]
        assert p["pass"] == all(t["pass"] for t in tests)
        assert p["failed"] == [t["statistic"] for t in tests if not t["pass"]]
    assert v["check"]["pass"] is study["pass"] is True and v["notes"] == []
    env = pd.read_parquet(out / "envelopes.parquet")

    def series(name, col="rms"):
        e = env[env["series"] == name]
        return e["t_h"].to_numpy(), e[col].to_numpy()
    t, rms_n = series("north")
    rms = np.hypot(rms_n, series("east")[1])
    sig = np.hypot(series("sigma_north")[1], series("sigma_east")[1])
    cov = pd.read_parquet(out / "covariance.parquet")
    cov_h = np.hypot(cov["sigma_north_m"], cov["sigma_east_m"]).to_numpy()
    (a, b), = yaml.safe_load(path.read_text())["aiding"]["gnss"]["outages"]["windows_h"]
    inside = np.flatnonzero((t >= a - 1e-9) & (t < b - 1e-9))
    k = inside[np.argmax(rms[inside])]
    end, peak = v["headline"]
    for h, j in ((end, len(t) - 1), (peak, k)):
        assert h["t_h"] == pytest.approx(t[j], abs=1e-12)
        assert h["monte_carlo_rms_m"] == pytest.approx(rms[j], rel=1e-12)
        assert h["filter_sigma_m"] == pytest.approx(sig[j], rel=1e-12)
        c = int(np.argmin(np.abs(cov["t_h"].to_numpy() - t[j])))
        assert h["covariance_sigma_m"] == pytest.approx(cov_h[c], rel=1e-9)
    assert peak["outage_h"] == pytest.approx([t[inside[0]], t[inside[-1]]]) and peak["monte_carlo_rms_m"] > 5 * end["monte_carlo_rms_m"]
    text = _recorded_text(out / "recording.rrd", "/verdict")
    assert "check_gnss_outage" in text and "40 (seed 23)" in text
    assert "- **consistency (check)**: PASS at alpha = 0.01: " + ", ".join(f"{p} pass" for p in phases) in text
    assert f"Monte-Carlo RMS {peak['monte_carlo_rms_m']:.2f} m at {peak['t_h']:.2f} h" in text
    # the ANEES panel: its mean, band and expected value (the dof), and the share of epochs
    # outside the band recomputed here from envelopes.parquet and the chi-square band
    import rerun as rr
    names = None
    for ch in rr.chunk.RrdReader(str(out / "recording.rrd")).stream():
        if ch.entity_path == "/consistency/nees_navigation":
            rb = ch.to_record_batch()
            if ch.is_static:
                names = rb.column("SeriesLines:names").to_pylist()[-1]
            else:
                values = np.array(rb.column("Scalars:scalars").to_pylist())
    lo, hi = consistency.epoch_band(7, 40)
    _, mean = series("nees_navigation", "mean")
    share = np.mean((mean < lo) | (mean > hi))
    assert names[1] == f"99 % band, low ({100 * share:.0f} % of epochs outside)" and names[3] == "expected: 7", names
    np.testing.assert_array_equal(values[:, 3], 7.0)
    np.testing.assert_allclose(values[:, 1:3], np.broadcast_to([lo, hi], (len(values), 2)), rtol=1e-12)
    # rebuilt without simulating (``insbench record``), the recording keeps the judgement
    from insbench.studies import study as study_mod
    (out / "recording.rrd").unlink()
    s = study_mod.record(out)
    assert s["verdict"]["check"] == v["check"] == json.loads((out / "summary.json").read_text())["verdict"]["check"]
    assert "PASS at alpha = 0.01: alignment pass" in _recorded_text(out / "recording.rrd", "/verdict")


def _the_bias_series_are_the_checks_errors_and_honest(out, path):
    """The bias series of the batch files (``worker.bias_series``: each estimated bias's
    estimate minus the truth and the filter's sigma of it) are, at every record of every
    run, the raw estimate less the drawn bias left after the compensation (written out
    here) and the square roots of the judged covariance's diagonal;
    at the last record the 40 runs' sum of (error / sigma)^2 of each of the six lies in
    chi^2(40)'s 99 % band, Sidak over the six (the filter's sigma of a bias is honest: of
    the drawn biases where it has learnt nothing, of what it learnt elsewhere); the
    recording draws +-3 times the RMS of that sigma, in deg/h and ug."""
    import numpy as np
    from insbench import scenario, units as u
    from insbench.runs import storage, worker
    sc = scenario.load(path).with_analysis(runs=40)
    assert worker.bias_blocks(sc) == ("b_g", "b_a")
    found = storage.select(storage.scan(out, sc.run_identity()), 40)[0]

    def read(key):
        return np.concatenate([np.array(storage.mapped(p, key)[:len(ids)]) for p, ids in found])
    x, comp, P = read("x_judged"), read("comp"), read("P_judged")
    k = x.shape[-1]
    drawn = np.concatenate([read("b_g"), read("b_a")], axis=1)  # (N, 6): gyro, then accelerometer
    want = x[..., 7:13] - (drawn[:, None, :] - comp)  # the bias left after the compensation
    P = P.reshape(P.shape[:2] + (k, k))
    level = consistency.sidak(0.01, 6)
    lo, hi = stats.chi2(40).ppf(level / 2), stats.chi2(40).isf(level / 2)
    for i, (b, a) in enumerate((b, a) for b in ("b_g", "b_a") for a in "xyz"):
        e, sig = read(f"bias_{b}_{a}"), read(f"sigma_{b}_{a}")
        np.testing.assert_array_equal(e, want[..., i])
        np.testing.assert_array_equal(sig, np.sqrt(P[..., 7 + i, 7 + i]))
        q = float(np.sum((e[:, -1] / sig[:, -1]) ** 2))
        assert lo <= q <= hi, (b, a, q, lo, hi)
    import rerun as rr
    scale = {"b_g": u.DPH, "b_a": u.UG}
    for b, a in (("b_g", "z"), ("b_a", "x")):
        (ch,) = [c for c in rr.chunk.RrdReader(str(out / "recording.rrd")).stream()
                 if c.entity_path == f"/biases/{b}_{a}/filter" and not c.is_static]
        v = np.array(ch.to_record_batch().column("Scalars:scalars").to_pylist())
        np.testing.assert_allclose(v[:, 0], 3 * np.sqrt(np.mean(read(f"sigma_{b}_{a}") ** 2, axis=0)) / scale[b],
                                   rtol=1e-12)


def _recorded_nees_is_the_diagnostics(out, path, study):
    """The ANEES series the batch files hold for the recording and the figure (the INS's
    navigation errors against the filter's P, per sub-state, ``worker.nees_sub_states``) are,
    at the phases' records, the check's diagnostics (the filter's estimate minus the truth,
    ``check.estimation_errors``, the same errors after the ES-KF's feedback): one number
    reached by two paths through the layout."""
    import numpy as np
    from insbench import scenario
    from insbench.runs import storage
    sc = scenario.load(path).with_analysis(runs=40)
    found = storage.select(storage.scan(out, sc.run_identity()), 40)[0]

    def read(key):
        return np.concatenate([np.array(storage.mapped(p, key)[:len(ids)]) for p, ids in found])
    t = np.array(storage.mapped(found[0][0], "t"))
    epochs = dict(check._epochs(t, np.isfinite(read("nis_gnss")[:1])))
    diag = {(d["phase"], d["statistic"]): d["value"] for d in study["diagnostics"]}
    for phase in ("alignment", "aided", "outage 1", "recovery 1"):
        for sub in ("position", "velocity", "attitude"):
            recorded = read(f"nees_{sub}")[:, epochs[phase]].mean()
            assert recorded == pytest.approx(diag[(phase, f"NEES {sub}")], rel=1e-9), (phase, sub)


class _exit2:
    """Collects an exit status given by return or by SystemExit."""

    def __enter__(self):
        self.code = None
        return self

    def __exit__(self, kind, value, tb):
        if kind is SystemExit:
            self.code = value.code
            return True
        return False


def test_the_pytest_helper_passes_a_correct_filter_and_raises_with_the_table(tmp_path):
    """``insbench.testing.assert_consistent``: the ES-KF on the check scenario (40 runs)
    passes and returns the study's document; the same filter told 4 R raises AssertionError
    whose message is the table, the failing NIS test in it."""
    from pathlib import Path
    from insbench import scenario
    from insbench.scenario.schema import FilterSection
    from insbench.testing import assert_consistent
    path = Path(__file__).resolve().parents[2] / "scenarios/aided/check_gnss_outage.yaml"
    doc = assert_consistent(path, "eskf", runs=40, out=tmp_path, workers=1)
    assert doc["pass"] and doc["runs"] == 40
    sc = scenario.load(path)
    told_4R = sc.model_copy(update={"filter": FilterSection(measurement_noise_scale=4.0)})
    with pytest.raises(AssertionError, match="NIS gnss") as e:
        assert_consistent(told_4R, runs=40, out=tmp_path, workers=1)
    assert "FAIL" in str(e.value)


@pytest.mark.parametrize("runs", ["0", "1", "3"])
def test_too_few_runs_are_refused_before_any_work(tmp_path, runs):
    """``check --runs 0/1/3``: one line, exit 2, and no results folder made (it had written
    one and then refused, after the Monte-Carlo)."""
    from pathlib import Path
    from conftest import cli_in_process
    path = Path(__file__).resolve().parents[2] / "scenarios/aided/check_gnss_outage.yaml"
    r = cli_in_process("check", path, "--runs", runs, "--out", tmp_path / "c", "--quiet")
    err = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(err) == 1, r.stderr
    assert f"analysis.runs (or --runs): a check needs at least 4 runs" in err[0] and f"got {runs}" in err[0], err
    assert not (tmp_path / "c").exists()


@pytest.mark.parametrize("name, hours, tests", [("dvl_24h_lock_loss", 3.5, 11), ("speed_log_24h_current", 1.0, 5)])
def test_the_plan_from_the_scenario_is_the_plan_its_runs_give(tmp_path, name, hours, tests):
    """``check.planned``: the tests a study's check will make, known from the scenario alone
    (its records' times and its aids' rates and outages), are those its runs' records give
    (the NIS finite where the aid measured): the shipped DVL study shortened to 3.5 h keeps
    two of its periodic losses of bottom lock (11 tests), the speed log's has none (5); at
    10 Hz, 2 runs, only their records looked at."""
    import numpy as np
    from pathlib import Path
    from insbench import scenario
    from insbench.runs import montecarlo, storage
    root = Path(__file__).resolve().parents[2]
    sc = scenario.load(root / f"scenarios/aided/{name}.yaml").with_navigation(hours)
    sc = sc.model_copy(update={"imu": sc.imu.model_copy(update={"rate_hz": 10.0})}).with_analysis(runs=2)
    montecarlo.simulate(sc, tmp_path / "o", workers=1, batch_size=2, progress=False)
    (path, ids), = storage.select(storage.scan(tmp_path / "o", sc.run_identity()), 2)[0]
    aids = list(sc.aiding.present())
    nis = np.stack([np.array(storage.mapped(path, f"nis_{a}")) for a in aids], axis=-1)
    found = check.plan(np.array(storage.mapped(path, "t")), np.isfinite(nis[0]).T, aids)
    assert check.planned(sc) == found and len(found) == tests, (check.planned(sc), found)


def test_without_runs_a_check_runs_what_its_tests_need_for_their_power(tmp_path, monkeypatch, capsys):
    """``insbench check`` without ``--runs`` on the CI check study (64 runs in its file):
    it judges on ``check.runs_for_power`` runs (the sum of each test's need for power 0.8),
    which it says in its JSON document with the alternative; the judging itself is stood in
    for (its statistics are the other tests')."""
    import json
    from pathlib import Path
    from insbench import cli, scenario
    path = Path(__file__).resolve().parents[2] / "scenarios/aided/check_gnss_outage.yaml"
    seen = []

    def judged(sc, out, alpha, **kw):
        seen.append(sc.analysis.runs)
        return {"scenario": sc.name, "filter": sc.filter_name, "runs": sc.analysis.runs, "pass": True,
                "results": str(out), "tests": [], "diagnostics": [], "outputs": {},
                "alternative": consistency.ALTERNATIVE, "runs_for_power": check.runs_for_power(sc, alpha)}
    monkeypatch.setattr(check, "check", judged)
    assert cli.main(["check", str(path), "--json", "--quiet", "--out", str(tmp_path / "o")]) == 0
    need = check.runs_for_power(scenario.load(path), 0.01)
    assert seen == [need] and need == sum(check.runs_each_needs(check.planned(scenario.load(path)), 0.01))
    doc = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert doc["studies"][0]["runs_for_power"] == need > scenario.load(path).analysis.runs
    # each test's need is the fewest runs with power 0.8 at its Sidak level
    todo = check.planned(scenario.load(path))
    level = consistency.sidak(0.01, len(todo))
    for (_, statistic, _, aid), n in zip(todo, check.runs_each_needs(todo, 0.01)):
        assert check.power_of(statistic, aid, n, level) >= 0.8 > check.power_of(statistic, aid, n - 1, level)
