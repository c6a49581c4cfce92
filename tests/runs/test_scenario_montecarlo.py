"""Scenario files, the Monte-Carlo runner (determinism, resume, output safety) and the CI
Monte-Carlo checks against the covariance."""

import json
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from insbench import cli, paper, scenario, units as u
from insbench.estimation import errormodel
from insbench.runs import montecarlo, run, storage
from insbench.studies import table4
from insbench.truth.motions import after_alignment

from conftest import LAT, table4_motions

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = sorted((ROOT / "scenarios").glob("*/*.yaml"))


def small(sc, runs=4, nav_h=1.0, rate=10.0, align_h=0.25):
    """A cheap variant of a scenario for tests."""
    return sc.model_copy(update={
        "imu": sc.imu.model_copy(update={"rate_hz": rate}),
        "navigation": sc.navigation.model_copy(update={"duration_h": nav_h}),
        "alignment": sc.alignment.model_copy(update={"duration_h": align_h}),
        "analysis": sc.analysis.model_copy(update={"runs": runs}),
    })


@pytest.mark.parametrize("path", SCENARIOS, ids=[p.name for p in SCENARIOS])
def test_shipped_scenarios_validate(path):
    sc = scenario.load(path)
    assert sc.description
    sc.trajectory(), sc.imu_spec(), sc.alignment_config()


def test_table4_files_cover_every_row_and_build_the_motions():
    rows = table4.table4_scenarios()
    assert [r for r, _ in rows] == list(range(1, 8))
    sc = dict(rows)[3]
    traj = sc.trajectory()
    ref = after_alignment(table4_motions(LAT)["turn90_every_2h"], 3600.0)
    from insbench.truth.trajectory import Trajectory
    t = np.array([0.0, 3600.0, 3600 + 7200 + 10.0, 3600 + 3 * 7200 + 30.0])
    np.testing.assert_allclose(traj.at(t)[:, 7], Trajectory(ref).at(t)[:, 7], atol=1e-12)
    # the all-errors set adds the cited scale factors and misalignments
    spec = sc.with_errors_set("all").imu_spec()
    assert np.all(spec.gyro.scale_factor == 2e-6) and np.all(spec.accel.misalignment > 0)
    assert np.all(sc.imu_spec().gyro.scale_factor == 0.0)


@pytest.mark.parametrize("which", ["section4", "all"])
def test_scenario_survives_the_json_round_trip_to_the_workers(which):
    sc = scenario.load(ROOT / "scenarios/table4/row3_turn90_every_2h.yaml").with_errors_set(which)
    back = scenario.Scenario.model_validate_json(sc.canonical_json())
    assert back == sc and back.imu_spec() == sc.imu_spec()
    assert back.imu_spec().gyro.bias == pytest.approx(0.0011 * u.DPH)


def test_sha256_ignores_formatting():
    text = (ROOT / "scenarios/examples/fog_grade_72h.yaml").read_text()
    a = scenario.loads(text)
    b = scenario.loads("# another comment\n" + text.replace("lat_deg: 36.0", "lat_deg: 36"))
    assert a.sha256() == b.sha256()
    assert a.with_analysis(seed=1).sha256() != a.sha256()
    # where and how fast to compute is not part of the identity
    assert a.with_analysis(workers=7, batch_runs=3, scheduler="tcp://127.0.0.1:8786").sha256() \
        == a.sha256()


def test_schema_lists_the_sections(capsys):
    assert cli.main(["schema"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert {"site", "motion", "errors", "alignment", "analysis", "outputs"} <= set(s["properties"])


def test_validate_reports_one_line_per_bad_file(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\nsite: {lat_deg: 36}\nerrors: {preset: paper_section4}\n"
                   "analysis: {runz: 3}\n")
    assert cli.main(["validate", str(bad), str(SCENARIOS[0])]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "analysis.runz" in err[0] and str(bad) in err[0]


# ------------------------------------------------------------------ the runner

@pytest.fixture(scope="module")
def tiny():
    return small(scenario.load(ROOT / "scenarios/table4/row3_turn90_every_2h.yaml"), runs=4)


def _arrays(out):
    ident = scenario.load(Path(out) / "scenario.yaml").run_identity()
    res = [storage.load_batch(f, ident) for f in sorted((Path(out) / "runs").glob("batch_*.npz"))]
    return {k: np.concatenate([r[k] for r in res]) for k in ("run", "trms", "north", "east", "phi_D")}


def test_same_numbers_for_1_and_2_workers_and_dask(tiny, tmp_path):
    r1 = montecarlo.simulate(tiny, tmp_path / "w1", workers=1, progress=False)
    r2 = montecarlo.simulate(tiny, tmp_path / "w2", workers=2, batch_size=1, progress=False)
    r3 = montecarlo.simulate(tiny, tmp_path / "dask", workers=2, cluster="local", batch_size=3,
                             progress=False)
    a1, a2, a3 = (_arrays(tmp_path / d) for d in ("w1", "w2", "dask"))
    for k in a1:
        assert np.array_equal(a1[k], a2[k]) and np.array_equal(a1[k], a3[k]), k
    assert r1.trms_m == r2.trms_m == r3.trms_m


def test_resume_recomputes_missing_and_damaged_batches(tiny, tmp_path):
    ref = montecarlo.simulate(tiny, tmp_path / "ref", workers=1, batch_size=1, progress=False)
    out = tmp_path / "resumed"
    montecarlo.simulate(tiny, out, workers=1, batch_size=1, progress=False)
    files = sorted((out / "runs").glob("batch_*.npz"))
    files[0].unlink()  # lost
    files[1].write_bytes(files[1].read_bytes()[:-100])  # truncated
    data = dict(np.load(files[2]))
    data["trms"] = data["trms"] * 1.01  # silently altered: the checksum catches it
    np.savez(files[2], **data)
    again = montecarlo.simulate(tiny, out, workers=1, batch_size=1, progress=False)
    assert again.trms_m == ref.trms_m
    assert again.runs.equals(ref.runs)


def test_output_directory_of_another_scenario_is_refused(tiny, tmp_path):
    storage.prepare(tmp_path, tiny)
    other = tiny.with_analysis(seed=99)
    with pytest.raises(storage.OutputError, match="another scenario"):
        storage.prepare(tmp_path, other)
    storage.prepare(tmp_path, other, force=True)
    # a study that grows, or is described anew, is the same study
    storage.prepare(tmp_path, other.with_analysis(runs=99, percentiles=[50.0]).model_copy(
        update={"description": "more runs"}))


def test_cli_run_json(tiny, tmp_path, capsys):
    path = tmp_path / "tiny.yaml"
    import yaml
    path.write_text(yaml.safe_dump(tiny.model_dump(mode="json")))
    assert cli.main(["run", str(path), "--runs", "2", "--out", str(tmp_path / "o"), "--json",
                     "--quiet", "--workers", "1"]) == 0
    s = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert s["scenario"] == tiny.name and s["runs"] == 2
    assert set(s["trms_nmi"]) == {"covariance", "monte_carlo", "monte_carlo_stderr", "index"}
    assert Path(s["outputs"]["envelopes"]).exists()


# ------------------------------------------------------------------ CI Monte-Carlo checks

def _ci_runs(row, which, tmp_path, runs=64):
    sc = small(dict(table4.table4_scenarios())[row].with_errors_set(which), runs=runs, nav_h=6.0,
               align_h=1.0)
    res = montecarlo.simulate(sc, tmp_path, workers=2, progress=False)
    files = sorted((tmp_path / "runs").glob("*.npz"))
    data = {k: np.concatenate([np.load(f)[k] for f in files])
            for k in ("north", "east", "b_g", "b_a", "K_g", "K_a")}
    t = np.load(files[0])["t"]
    align = sc.alignment_config().duration
    hours = (2, 4, 6)
    c, _ = run.covariance_run(sc.trajectory(), sc.imu_spec(), sc.alignment_config(), sc.navigate_s,
                              sc.analysis.covariance_step_s, full_at=[align + h * 3600.0 for h in hours])
    return sc, res, data, t, c, hours, align


@pytest.fixture(scope="module", params=[(2, "section4"), (3, "section4"), (3, "all")],
                ids=["row2", "row3", "row3-all-errors"])
def ci_runs(request, tmp_path_factory):
    row, which = request.param
    return (row,) + _ci_runs(row, which, tmp_path_factory.mktemp(f"ci{row}{which}"))


def _sensor_values(layout, d):
    """Each run's drawn sensor constants in the layout's state order (n_runs, n_sensor)."""
    from insbench.estimation.errormodel import OFFDIAG
    cols = []
    for name, _, size in layout.blocks:
        triad = "g" if name.endswith("_g") else "a"
        K = d[f"K_{triad}"]
        if name.startswith("b_"):
            cols.append(d[f"b_{triad}"])
        elif name.startswith("sf_"):
            cols.append(np.einsum("rii->ri", K) - 1.0)
        elif name.startswith("ma_"):
            cols.append(np.stack([K[:, i, j] for i, j in OFFDIAG], axis=1))
        else:
            raise AssertionError(f"no drawn values stored for {name}")
    return np.hstack(cols)


def test_monte_carlo_second_moments_ci(ci_runs):
    """64 runs, 1 h alignment + 6 h at 10 Hz (rows 1 and 3, section-4 errors): the sample second
    moment of the north and east errors at 2, 4 and 6 h inside chi-square bounds of the
    covariance.  Zero-mean errors: sum(x^2)/sigma^2 ~ chi2(64); six comparisons per row at a
    false-alarm rate of 1e-3 per row (Bonferroni).  (Coarse: it catches variance errors of a
    factor ~1.6 and more; the conditional test below is the sharp one.)"""
    row, sc, res, d, t, c, hours, _ = ci_runs
    n = len(d["north"])
    alpha = 1e-3 / 6
    lo, hi = stats.chi2.ppf([alpha / 2, 1 - alpha / 2], n)
    for hour in hours:
        i = np.searchsorted(t, hour * 3600.0 - 1e-6)
        k = np.searchsorted(c.t - c.t[0], hour * 3600.0 - 1e-6)
        for x, j in ((d["north"], 0), (d["east"], 1)):
            ratio = np.sum(x[:, i] ** 2) / c.P_ne[k, j, j]
            assert lo < ratio < hi, (row, hour, j, ratio / n)


def test_monte_carlo_conditioned_on_the_drawn_biases_ci(ci_runs):
    """Sharper: given each run's drawn biases s, the covariance predicts its position error as
    Gaussian with mean P_ps P_ss^-1 s and covariance P_pp - P_ps P_ss^-1 P_sp (the joint covariance
    of the INS errors and the sensor constants, alignment included).  Sum over runs of the
    squared Mahalanobis residuals ~ chi2(2 n) at each of 2, 4, 6 h; Bonferroni over the three
    epochs at 1e-3 per row.  A wrong sign or scale in the error model moves the conditional
    mean by many residual sigmas; a 30 % error in the noise scales the residual variance by 1.7."""
    row, sc, res, d, t, c, hours, align = ci_runs
    n = len(d["north"])
    layout = c.layout
    s_idx = np.arange(errormodel.N_NAV, layout.n)
    s = _sensor_values(layout, d)
    alpha = 1e-3 / 3
    lo, hi = stats.chi2.ppf([alpha / 2, 1 - alpha / 2], 2 * n)
    for hour in hours:
        P = c.P_full[align + hour * 3600.0]
        # (dlat, dlon) -> metres north, east (rows 2 and 3 stay at the site)
        Tm = errormodel.position_to_metres(sc.site.lat_deg * u.DEG, sc.site.height_m)[:2, :2]
        Pps = Tm @ P[:2][:, s_idx]
        Pss = P[np.ix_(s_idx, s_idx)]
        gain = Pps @ np.linalg.inv(Pss)
        Sigma = Tm @ P[:2, :2] @ Tm - gain @ Pps.T
        i = np.searchsorted(t, hour * 3600.0 - 1e-6)
        r = np.column_stack([d["north"][:, i], d["east"][:, i]]) - s @ gain.T
        m2 = np.einsum("ri,ij,rj->", r, np.linalg.inv(Sigma), r)
        assert lo < m2 < hi, (row, hour, m2 / (2 * n))


def test_row_figure_case_two_ways_to_the_trms(ci_runs, tmp_path):
    """The row figure's Monte-Carlo TRMS curve (the root of the runs' mean squared TRMS
    curve) ends on the ensemble TRMS the table prints (per-run TRMS, root mean square): two
    summaries of the same batch files.  Its covariance curve ends on the covariance TRMS.
    The 95 % radial bound of a 2-D Gaussian lies between the circular case's
    sqrt(-2 ln 0.05)/sqrt(2) = 1.731 x RMS radial and the line's 1.960 x RMS radial."""
    from insbench.outputs import figures
    row, sc, res, d, t, c, hours, _ = ci_runs
    case = table4.row_figure_case(row, sc, c, res)
    assert case["mc"]["trms"][-1] == pytest.approx(res.trms_m, rel=1e-9)
    assert case["cov"]["trms"][-1] == pytest.approx(c.trms, rel=1e-12)
    ratio = case["cov"]["bound"][1:] / case["cov"]["rms"][1:]
    assert np.all(ratio > np.sqrt(-2 * np.log(0.05)) / np.sqrt(2) - 1e-9) and np.all(ratio < 1.959964 + 1e-9)
    assert case["paper"] == pytest.approx(paper.TABLE4_NMI[row][sc.errors.set == "all"] * u.NMI)
    figures.row_figure(tmp_path / "row.png", case)
    assert (tmp_path / "row.png").stat().st_size > 0
