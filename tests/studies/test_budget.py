"""The error budget (``estimation.budget``, ``studies.budget``) and the spec solver on a scenario
(``studies.spec``).

* Additivity: the sources' shares sum to the covariance analysis's own covariance (every
  epoch's north/east block, the full state at the end, the TRMS), to 1e-9 relative, on a
  stationary and two manoeuvring Table 4 rows with every error term and the alignment filter
  (and with the independent alignment and none).
* Physics: at rest the gyrocompass heading error cancels the east gyro bias's effect (its
  share of row 1 is nil), and turning 180 deg after the alignment doubles it instead (row 2:
  the paper's row 2 worse than row 1 is this line).
* A second method: for three sources on row 2 with every error term (the east gyro bias; the
  accelerometer misalignment yz, row 2's largest line: the vertical specific force into the
  y axis, a tilt the alignment levels away until the turn doubles it; one ARW axis), a
  Monte-Carlo of 200 runs with that source alone in the truth (the filter the whole spec's,
  as in the budget) gives a mean TRMS^2 whose 95 % confidence interval (1.96 standard errors
  of the mean, from the runs) holds the source's budget line.
* The spec solver: with the independent alignment on row 1 it reproduces the closed form
  (eqs 48 + 58) within 1 %; with the alignment filter it reports its own, larger value.
"""

import json

import numpy as np
import pytest

from insbench import scenario, units as u
from insbench.analysis import index, metrics
from insbench.estimation import alignment, budget
from insbench.runs import run
from insbench.studies import spec as spec_solver
from insbench.studies.table4 import SCENARIO_DIR
from insbench.sensors import imu_errors
from insbench.timing import Timing

NAV = 6 * u.HOUR


def _row(name, which="all"):
    return scenario.load(SCENARIO_DIR / "table4" / f"{name}.yaml").with_errors_set(which)


@pytest.mark.parametrize("name,align", [("row1_stationary", "filter"), ("row2_heading180", "filter"),
                                        ("row7_10kn_turn_180_in_1h", "filter"),
                                        ("row2_heading180", "independent"), ("row2_heading180", "none")])
def test_the_shares_add_up_to_the_covariance(name, align):
    sc = _row(name)
    args = (sc.trajectory(), sc.imu_spec(), sc.alignment_config(), NAV, 10.0, align)
    b = budget.analyse(*args, vertical=sc.vertical())
    res, _ = run.covariance_run(*args, vertical=sc.vertical())
    whole = res.P_ne[:, :2, :2]
    assert np.max(np.abs(b.P_ne.sum(axis=0) - whole)) <= 1e-9 * np.max(np.abs(whole))
    d = np.sqrt(np.diag(res.P_end))
    assert np.all(np.abs(b.P_end.sum(axis=0) - res.P_end) <= 1e-9 * np.outer(d, d))
    assert np.sqrt(b.trms2.sum()) == pytest.approx(res.trms, rel=1e-9)
    assert np.all(b.trms2 >= 0.0) and np.all(b.horizontal_ms >= -1e-9 * whole.max())
    # every error term of the spec is a source, per axis or slot, under the scenario's key
    keys = set(b.keys)
    assert {"gyro_bias_dph", "arw_dpsh", "accel_bias_ug", "gyro_sf_ppm", "gyro_misalignment_arcsec",
            "accel_sf_ppm", "accel_misalignment_arcsec"} <= keys
    assert sum(k == "accel_misalignment_arcsec" for k in b.keys) == 6
    assert (budget.REFERENCE_NOISE in keys) == (align == "filter")


def test_an_aided_budget_adds_up_to_the_aided_covariance():
    """scenarios/aided/check_gnss_outage.yaml: the shares of the closed loop through the
    alignment and the GNSS-aided navigation with its outage (each aid's measurement noise a
    source) sum to ``study.aided_covariance``'s covariance (1e-9); the GNSS noise has a share,
    and the largest of the position variance at the end, where the GNSS is back."""
    from insbench.studies import budget as budgets
    from insbench.studies.study import aided_covariance
    sc = scenario.load(SCENARIO_DIR / "aided" / "check_gnss_outage.yaml")
    trms, res, _ = aided_covariance(sc)
    b = budgets.scenario_budget(sc)
    whole = res.P_ne[:, :2, :2]
    assert np.max(np.abs(b.P_ne.sum(axis=0) - whole)) <= 1e-9 * np.max(np.abs(whole))
    d = np.sqrt(np.diag(res.P_end))
    assert np.all(np.abs(b.P_end.sum(axis=0) - res.P_end) <= 1e-9 * np.outer(d, d) + 1e-300)
    assert np.sqrt(b.trms2.sum()) == pytest.approx(trms, rel=1e-9)
    doc = budgets.document(sc, b)
    gnss = next(x for x in doc["sources"] if x["name"] == "gnss noise")
    assert gnss["share"] > 0.05 and gnss["position_share"] == max(x["position_share"] for x in doc["sources"])
    assert budget.REFERENCE_NOISE in b.names


def test_the_east_gyro_bias_is_cancelled_at_rest_and_doubled_by_the_turn():
    """Row 1: the gyrocompassed heading error -eps_E / (Omega cos L) and the east bias cancel
    in the navigation errors (a share below 1e-3); row 2 turns the bias to the west while
    the heading error stays: their effects add (a share above 10 %)."""
    shares = {}
    for name in ("row1_stationary", "row2_heading180"):
        sc = _row(name, "section4")
        b = budget.analyse(sc.trajectory(), sc.imu_spec(), sc.alignment_config(), NAV, 10.0,
                           vertical=sc.vertical())
        shares[name] = b.trms2[b.names.index("gyro_bias_dph y")] / b.trms2.sum()
    assert shares["row1_stationary"] < 1e-3 and shares["row2_heading180"] > 0.10, shares


class _Silent:
    """An aid stream without noise: the alignment reference's noise left out of the truth
    (the filter keeps its R), so a Monte-Carlo run holds one source alone."""

    def standard_normal(self, shape):
        return np.zeros(shape)


@pytest.fixture(scope="module")
def row2_short():
    """Row 2's motion and every error term: 30 min alignment, 6 h navigation, 10 Hz."""
    from insbench.truth.motions import after_alignment
    from insbench.truth.trajectory import Trajectory
    from conftest import LAT, table4_motions
    config = alignment.AlignmentConfig(duration=1800.0, coarse=300.0)
    traj = Trajectory(after_alignment(table4_motions(LAT)["heading180"], config.duration))
    return traj, _row("row2_heading180").imu_spec(), config


@pytest.mark.parametrize("source", ["gyro_bias_dph y", "accel_misalignment_arcsec yz", "arw_dpsh y"])
def test_a_source_alone_in_a_monte_carlo_matches_its_budget_line(row2_short, source):
    traj, spec, config = row2_short
    b = budget.analyse(traj, spec, config, NAV, 10.0)
    layout = b.layout
    alone = {s.name: s for s in budget.sources(layout, spec, config)}[source]
    runs = 200
    ss = np.random.SeedSequence(16).spawn(runs)
    imu = [np.random.default_rng(s) for s in ss]
    errors = imu_errors.draw(alone.spec, imu)
    res = run.align_and_navigate(traj, spec, errors, imu, [_Silent()] * runs, config,
                                 Timing.for_alignment(config, 0.1, 10.0, NAV))
    e = res.errors()
    ms = metrics.trms(e["north"], e["east"]) ** 2
    mean, se = ms.mean(), ms.std(ddof=1) / np.sqrt(runs)
    line = b.trms2[b.names.index(source)]
    assert abs(mean - line) <= 1.96 * se, (source, mean, line, se)
    assert line > 0.01 * b.trms2.sum()  # a line that matters, not a vanishing one


def test_the_spec_solver_meets_the_closed_form_where_their_assumptions_meet():
    """Row 1 (stationary), the section-4 errors, 1 nmi in 24 h, gyro bias = ARW: with the
    attitude errors independent of the biases (the closed form's assumption) within 1 % of
    eqs 48 + 58; with the alignment filter the east gyro bias is cancelled (the test above),
    so the filter's answer is larger; both meet the target by their own covariance."""
    sc = _row("row1_stationary", "section4")
    keys = ["gyro_bias_dph", "arw_dpsh"]
    closed, _ = index.solve_spec(u.NMI, 30 * u.UG, 36 * u.DEG, 24 * u.HOUR)
    ind = spec_solver.solve(sc, u.NMI, 24, keys, align="independent")
    real = spec_solver.solve(sc, u.NMI, 24, keys)
    assert ind["values"]["gyro_bias_dph"] == pytest.approx(closed / u.DPH, rel=0.01)
    assert ind["values"]["arw_dpsh"] == ind["values"]["gyro_bias_dph"]
    assert real["values"]["gyro_bias_dph"] > 1.02 * ind["values"]["gyro_bias_dph"]
    for r in (ind, real):
        assert r["trms_nmi"] == pytest.approx(1.0, rel=1e-4) and r["runs"] <= 5


def test_budget_and_spec_through_the_command_line(tmp_path, capsys):
    """``insbench budget --json``: the document's trms2_nmi2 add up to total_trms_nmi squared;
    ``--out`` writes the three files; ``insbench spec SCENARIO --json`` carries the solved
    values under the scenario's error keys; bad input is one line and exit 2."""
    from insbench import cli
    path = str(SCENARIO_DIR / "table4" / "row1_stationary.yaml")
    assert cli.main(["budget", path, "--at-hours", "6", "--json", "--out", str(tmp_path / "b")]) == 0
    doc = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert doc["hours"] == 6.0 and {"name", "trms2_nmi2", "share"} <= set(doc["sources"][0])
    assert sum(s["trms2_nmi2"] for s in doc["sources"]) == pytest.approx(doc["total_trms_nmi"] ** 2, rel=1e-12)
    assert sorted(p.name for p in (tmp_path / "b").iterdir()) == ["budget.json", "budget.md", "budget.png"]
    assert cli.main(["spec", path, "--target-nmi", "1", "--hours", "24", "--solve", "arw_dpsh",
                     "--json"]) == 0
    said = capsys.readouterr()
    doc = json.loads(said.out.strip().splitlines()[-1])
    assert set(doc) >= {"arw_dpsh", "trms_nmi"} and doc["arw_dpsh"] > 0
    # each covariance run of the solver said on stderr as it starts and when it is done
    runs = [ln for ln in said.err.splitlines() if ln.startswith("insbench: spec: covariance run ")]
    assert len(runs) == 2 * doc["covariance_runs"] and runs[0].startswith(
        "insbench: spec: covariance run 1 (at most 14), arw_dpsh = "), runs[:2]
    for argv, field in ((["budget", path, "--at-hours", "25"], "--at-hours"),
                        (["budget", path, "--at-hours", "0.001"], "--at-hours"),
                        (["spec", path, "--solve", "gyro_bias"], "--solve"),
                        (["spec", path, "--solve", "gyro_bias_dph,arw_dpsh", "--ratio", "1"], "--ratio"),
                        (["spec", path, "--lat-deg", "40"], "--lat-deg"),
                        (["spec", path, "--hours", "30"], "--hours")):
        assert cli.main(argv) == 2, argv
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and field in err[0], (argv, err)


def test_the_sensitivity_is_a_covariance_run_with_the_group_scaled():
    """Where the analysis is linear in the variances (the independent alignment), the
    sensitivity's TRMS with the gyro bias x3 and with the ARW x0.1 is a covariance run with
    that spec (1e-9); at scale 1 every curve is the scenario's TRMS."""
    from insbench.studies import budget as budgets, scan
    sc = _row("row1_stationary", "section4")
    b = budget.analyse(sc.trajectory(), sc.imu_spec(), sc.alignment_config(), NAV, 10.0, "independent")
    doc = budgets.document(sc, b)
    curves = scan.sensitivity(doc, [0.1, 1.0, 3.0])
    for key, k, at in (("gyro_bias_dph", 3.0, 2), ("arw_dpsh", 0.1, 0)):
        terms = {**sc.errors.terms().model_dump(), key: 0.0011 * k}
        res, _ = run.covariance_run(sc.trajectory(), imu_errors.ImuSpec.from_field_units(**terms),
                                    sc.alignment_config(), NAV, 10.0, "independent")
        assert curves[key][at] == pytest.approx(res.trms / u.NMI, rel=1e-9), key
    assert all(c[1] == pytest.approx(doc["total_trms_nmi"], rel=1e-12) for c in curves.values())


def test_the_scans_through_the_command_line(tmp_path, capsys):
    """``insbench scan``: the latitude scan's TRMS at the scenario's own latitude is its
    covariance TRMS, and at 60 deg the covariance of the scenario moved there; the duration
    curve ends at the budget's total; the figures and scan.json are written."""
    from insbench import cli
    from insbench.studies import scan
    from insbench.studies.study import covariance_trms
    path = str(SCENARIO_DIR / "table4" / "row1_stationary.yaml")
    out = tmp_path / "s"
    assert cli.main(["scan", path, "--latitudes", "36,60", "--workers", "1", "--out", str(out),
                     "--json"]) == 0
    doc = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    sc = scenario.load(path)
    own = covariance_trms(sc)[0] / u.NMI
    at60 = covariance_trms(scan.with_latitude(sc, 60.0))[0] / u.NMI
    assert doc["latitude"]["trms_nmi"] == pytest.approx([own, at60], rel=1e-12)
    assert abs(at60 - own) > 0.01 * own  # the scan did move the scenario (the Earth rate's share)
    assert doc["duration"]["TRMS over [0, T]"][-1] == pytest.approx(doc["total_trms_nmi"], rel=1e-9)
    assert sorted(p.name for p in out.iterdir()) == ["duration.png", "latitude.png", "scan.json",
                                                     "sensitivity.png"]
    assert cli.main(["scan", path, "--latitudes", "36,95", "--out", str(tmp_path / "t")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--latitudes" in err[0]


def test_the_table4_budget_figure_names_terms_in_words_and_sums_the_small_ones(monkeypatch):
    """The stacked figure's legend: each term in words (``KEY_WORDS``), the terms below
    ``SMALL_SHARE`` in every row summed into one "other" group, each bar's total unchanged."""
    from insbench.outputs import figures
    from insbench.studies import budget as budgets
    seen = {}
    monkeypatch.setattr(figures, "stacked_budget_figure",
                        lambda path, title, labels, groups: seen.update(labels=labels, groups=groups))
    docs = [(1, "section4", {"total_trms_nmi": 0.9, "sources": [
                {"key": "gyro_bias_dph", "share": 0.7}, {"key": "arw_dpsh", "share": 0.295},
                {"key": "accel_sf_ppm", "share": 0.003}, {"key": "coarse alignment tilt", "share": 0.002}]}),
            (1, "all", {"total_trms_nmi": 1.0, "sources": [
                {"key": "gyro_bias_dph", "share": 0.5}, {"key": "accel_bias_ug", "share": 0.49},
                {"key": "accel_sf_ppm", "share": 0.006}, {"key": "coarse alignment tilt", "share": 0.004}]})]
    budgets.table4_figure("unused.png", docs)
    groups = seen["groups"]
    assert list(groups)[:3] == ["gyro bias", "accelerometer bias", "gyro angle random walk"]
    other = [k for k in groups if k.startswith("other")]
    assert other == ["other (2 terms, each below 1 % in every row)"]
    assert groups[other[0]] == pytest.approx([0.005, 0.010])
    for i in range(2):
        assert sum(g[i] for g in groups.values()) == pytest.approx(1.0)
