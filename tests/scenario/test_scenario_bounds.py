"""Scenario bounds, strict types, the bounded YAML reader and the cost guard, in-process.

The same classes of bad input go through the real command line in
``test_hardening.py::test_bad_scenarios_through_the_command_line`` (the corpus in
``tests/bad_scenarios/``); these tests check the parts that corpus cannot: that every
field of the schema is bounded, what the reader accepts, and the cost estimate against
the arrays a run really keeps.
"""

import re

import numpy as np
import pytest

from pathlib import Path

from insbench import scenario
from insbench.runs import cost, worker
from insbench.scenario import ScenarioError, yaml_reader

from conftest import tiny_scenario

BASE = "name: ok\nsite: {lat_deg: 36.0}\nerrors: {preset: paper_section4}\n"


def _numeric_fields(schema):
    """(model, field, numeric sub-schema) of every number or integer in the JSON Schema."""
    models = {"Scenario": schema, **schema.get("$defs", {})}
    for model, d in models.items():
        for name, p in d.get("properties", {}).items():
            for c in [p] + p.get("anyOf", []) + [p.get("items", {})]:
                if c.get("type") in ("number", "integer"):
                    yield model, name, c


def test_every_number_in_the_schema_is_bounded_and_strings_are_bounded():
    schema = scenario.json_schema()
    fields = list(_numeric_fields(schema))
    found = {(m, n) for m, n, _ in fields}  # the walk reaches nested models, lists and optionals
    assert {("ErrorTerms", "gyro_bias_dph"), ("SineTerm", "period_s"), ("Analysis", "percentiles"),
            ("Analysis", "workers"), ("RepeatSegment", "count"), ("Site", "lat_deg")} <= found
    for model, name, c in fields:
        assert "minimum" in c or "exclusiveMinimum" in c, (model, name)
        assert "maximum" in c or "exclusiveMaximum" in c, (model, name)
    for model, d in {"Scenario": schema, **schema["$defs"]}.items():
        for name, p in d.get("properties", {}).items():
            for c in [p] + p.get("anyOf", []):
                if c.get("type") == "string" and "enum" not in c and "const" not in c:
                    assert "maxLength" in c, (model, name)


def test_floats_with_unsigned_exponents_are_floats():
    """YAML 1.1 reads 1e6 as a string; strict types would then refuse a plain number."""
    d = yaml_reader.load("a: 1e6\nb: 2.5E-3\nc: -1.0e300\nd: .5e1\ne: '1e6'\nf: 12\ng: 0\nh: 0.024\n")
    assert d == {"a": 1e6, "b": 2.5e-3, "c": -1e300, "d": 5.0, "e": "1e6", "f": 12, "g": 0, "h": 0.024}
    sc = scenario.loads(BASE.replace("paper_section4}", "paper_section4, set: all, "
                                     "additional: {accel_sf_ppm: 5e1}}"))
    assert sc.errors.additional.accel_sf_ppm == 50.0


def test_merge_keys_keep_their_meaning():
    d = yaml_reader.load("base: &b {x: 1, y: 2}\nc:\n  <<: *b\n  y: 3\n")
    assert d["c"] == {"x": 1, "y": 3}


@pytest.mark.parametrize("text, fragment", [
    ("a: 1\nb: {x: 1, x: 2}\n", "key 'x' given twice (lines 2 and 2)"),
    ("a: &x [1, *x]\n", "an alias refers to a node that contains it"),
    ("a: " + "[" * 65 + "]" * 65 + "\n", "nested deeper than 64 levels"),
    ("a: 007\n", "zero-padded number '007'"),
    ("a: 2:30:00\n", "base-60 number"),
    ("a: -" + "9" * 21 + "\n", "more than 20 digits"),
])
def test_reader_refuses(text, fragment):
    with pytest.raises(yaml_reader.YamlLimitError, match=re.escape(fragment)):
        yaml_reader.load(text)


def test_alias_expansion_is_counted_not_built():
    # 10 levels of 10: 1e10 values once expanded, a few hundred nodes as composed
    lines = ["l0: &a0 [x, x, x, x, x, x, x, x, x, x]"]
    lines += [f"l{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 10) + "]" for i in range(1, 10)]
    with pytest.raises(yaml_reader.YamlLimitError, match="alias bomb"):
        yaml_reader.load("\n".join(lines) + "\n")
    # a small expansion is fine
    assert len(yaml_reader.load("a: &a [1, 2]\nb: [*a, *a]\n")["b"]) == 2


def test_track_over_the_pole_refused_but_not_a_parallel_at_the_same_latitude():
    fast = "name: ok\nsite: {lat_deg: 88.0}\nerrors: {preset: paper_section4}\nmotion: {speed_kn: 30, heading_deg: %g}\n"
    with pytest.raises(ScenarioError, match="track reaches latitude 89"):
        scenario.loads(fast % 0)
    # heading 90 deg held is a rhumb line along the parallel: latitude stays at 88 deg
    assert scenario.loads(fast % 90).site.lat_deg == 88.0


def test_cost_guard_is_linear_in_runs_and_allows_the_shipped_scenarios():
    sc = scenario.load(Path(__file__).resolve().parents[2]
                       / "scenarios/table4/row1_stationary.yaml")
    c1, c2 = cost.cost(sc, 2), cost.cost(sc.with_analysis(runs=2 * sc.analysis.runs), 2)
    assert c2["samples"] == 2 * c1["samples"]
    assert c1["samples_per_run"] == pytest.approx(25 * 3600 * 100)  # 1 h + 24 h at 100 Hz
    assert cost.check_cost(sc, "row1.yaml", 2) == c1
    big = sc.with_analysis(runs=100_000).model_copy(
        update={"imu": sc.imu.model_copy(update={"rate_hz": 1000.0})})
    with pytest.raises(ScenarioError, match=r"row1.yaml: too large: about 9e\+12 IMU samples in all"):
        cost.check_cost(big, "row1.yaml", 2)


def test_cost_guard_counts_a_gravity_fields_nodes_and_frames():
    """A Gauss-Markov field keeps each run's drawn nodes (9 doubles, 200 per correlation
    distance along the track) and each worker the alignment's attitudes and records at every
    sample: the estimate grows by exactly that, and a short correlation on a long fast
    passage with many runs in flight is refused by memory before any work."""
    from insbench.truth.gravity import NODES_PER_CORRELATION
    from insbench import units as u
    root = Path(__file__).resolve().parents[2]
    sc = scenario.load(root / "scenarios/gravity/row4_rough_area.yaml")
    plain = sc.model_copy(update={"gravity": None})
    c, c0 = cost.cost(sc, 2), cost.cost(plain, 2)
    runs_in_flight = 2 * max(1, min(64, -(-sc.analysis.runs // 2)))
    nodes = 10 * u.KNOT * 25 * u.HOUR / (10 * u.KM / NODES_PER_CORRELATION) + 2
    align_samples = (3600.0 - sc.alignment.coarse_s) * sc.imu.rate_hz
    assert c["memory_bytes"] - c0["memory_bytes"] == pytest.approx(
        8.0 * (2 * align_samples * 19 + min(runs_in_flight, sc.analysis.runs) * nodes * 9), rel=1e-12)
    big = sc.with_analysis(runs=2000, batch_runs=1024).model_copy(update={
        "gravity": sc.gravity.model_copy(update={"correlation_km": 1.0}),
        "motion": sc.motion.model_copy(update={"speed_kn": 40.0})})
    with pytest.raises(ScenarioError, match="bytes of memory"):
        cost.check_cost(big, "rough.yaml", 2)


def test_disk_estimate_of_the_histories_matches_the_batch_results(tmp_path):
    """The part of the estimate that grows with runs (the decimated histories the batch
    files keep) against the bytes of those arrays in real batch results: not below them,
    and not more than 20 % above (10 series estimated as 12, three shared)."""
    sc, _ = tiny_scenario(tmp_path, runs=3, nav_h=2.0, rate=10.0, batch=3)
    res = worker.run_batch(sc.canonical_json(), [0, 1, 2])
    n_dec = int(sc.navigate_s / sc.outputs.decimation_s) + 1
    histories = sum(v.nbytes for v in res.values() if v.shape[-1:] == (n_dec,))
    est = cost.cost(sc, 1)["disk_bytes"]
    assert histories <= est <= 1.2 * histories


def test_extends_merges_mappings_and_replaces_lists(tmp_path):
    (tmp_path / "base").mkdir()
    (tmp_path / "base" / "b.yaml").write_text(
        "site: {lat_deg: 36.0, lon_deg: 127.0}\nerrors: {preset: paper_section4}\n"
        "analysis: {runs: 10, seed: 3, percentiles: [5, 50, 95]}\n")
    (tmp_path / "row.yaml").write_text(
        "extends: base/b.yaml\nname: row\nsite: {lat_deg: 40.0}\nanalysis: {percentiles: [50]}\n")
    sc = scenario.load(tmp_path / "row.yaml")
    assert (sc.site.lat_deg, sc.site.lon_deg) == (40.0, 127.0)  # merged key by key
    assert sc.analysis.percentiles == [50.0] and sc.analysis.runs == 10  # a list replaces
    # the identity is the merged content's: the same scenario written out in full
    full = scenario.loads("name: row\nsite: {lat_deg: 40.0, lon_deg: 127.0}\n"
                          "errors: {preset: paper_section4}\n"
                          "analysis: {runs: 10, seed: 3, percentiles: [50]}\n")
    assert sc.sha256() == full.sha256()


def test_table4_rows_share_their_base():
    root = Path(__file__).resolve().parents[2] / "scenarios/table4"
    rows = {f.name[:4]: scenario.load(f) for f in sorted(root.glob("row*.yaml"))}
    assert {r.alignment.method for k, r in rows.items() if k in ("row1", "row2", "row3")} == {"analytic"}
    assert {r.alignment.method for k, r in rows.items() if k >= "row4"} == {"inertial"}
    assert len({r.errors for r in rows.values()}) == 1 and len(rows) == 7


# ------------------------------------------------------------------ schema: descriptions, renames, speed

def test_every_field_of_the_json_schema_has_a_description():
    s = scenario.json_schema()
    missing = [f"{name}.{k}" for name, d in list(s["$defs"].items()) + [("Scenario", s)]
               for k, v in d.get("properties", {}).items() if not v.get("description")]
    assert missing == []


BASE = "name: x\nsite: {lat_deg: 36.0}\nerrors: {preset: paper_section4}\nalignment: {duration_h: 0.5}\n"


def test_renamed_turn_rates_read_with_a_deprecation_notice(capsys, tmp_path):
    """turn.rate_dph and swing.drift_dph (deg/h) are read as rate_dps and drift_dps (deg/s),
    with one notice each; the trajectory is the one the new names give."""
    from insbench import cli, units as u
    from insbench.scenario.schema import ScenarioDeprecation
    from insbench.truth.trajectory import YAW
    old = BASE + ("motion: {speed_kn: 10, heading_segments: [{type: turn, rate_dph: -15, duration_h: 2},"
                  " {type: repeat, count: 2, segments: [{type: swing, amplitude_deg: 10, period_h: 1,"
                  " duration_h: 1, drift_dph: 7.5}]}]}\n")
    new = BASE + ("motion: {speed_kn: 10, heading_segments: [{type: turn, rate_dps: -0.004166666666666667, "
                  "duration_h: 2}, {type: repeat, count: 2, segments: [{type: swing, amplitude_deg: 10, "
                  "period_h: 1, duration_h: 1, drift_dps: 0.0020833333333333333}]}]}\n")
    with pytest.warns(ScenarioDeprecation) as notes:
        a = scenario.loads(old, "old.yaml")
    assert len(notes) == 2
    assert "motion.heading_segments.0.rate_dph is deprecated" in str(notes[0].message)
    assert "motion.heading_segments.1.segments.0.drift_dph" in str(notes[1].message)
    b = scenario.loads(new, "new.yaml")
    t = np.array([0.0, 1800.0, 2.5 * 3600.0, 4.5 * 3600.0])
    np.testing.assert_allclose(a.trajectory().at(t)[:, YAW], b.trajectory().at(t)[:, YAW], atol=1e-12)
    assert a.trajectory().at(t)[2, YAW] == pytest.approx(-30 * u.DEG, abs=1e-9)  # -15 deg/h for 2 h
    with pytest.raises(ScenarioError, match="give rate_dps or the old rate_dph, not both"):
        scenario.loads(BASE + "motion: {heading_segments: [{type: turn, rate_dph: 1, rate_dps: 1, "
                       "duration_h: 1}]}\n", "both.yaml")
    path = tmp_path / "old.yaml"
    path.write_text(old)
    capsys.readouterr()
    assert cli.main(["validate", str(path)]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and all(line.startswith("warning: ") and "deprecated" in line for line in err)


def test_speed_segments_from_yaml():
    """Held while aligning, then 0 -> 10 kn in 1 h (linear), held: the speed over ground of
    the truth, and the distance run, 0.5 x 10 kn x 1 h + 10 kn x 1 h, along the meridian."""
    from insbench import units as u
    from insbench.truth.trajectory import LAT, VN
    sc = scenario.loads(BASE + "motion: {speed_kn: 0, speed_segments: [{type: hold, duration_h: 0.5},"
                        " {type: accelerate, speed_kn: 10, duration_h: 1}]}\nnavigation: {duration_h: 3}\n")
    a = 0.5 * 3600.0  # the alignment
    t = np.array([0.0, a, a + 1800.0, a + 3600.0, a + 5400.0, a + 9000.0])
    x = sc.trajectory().at(t)
    np.testing.assert_allclose(x[:, VN] / u.KNOT, [0, 0, 0, 5, 10, 10], atol=1e-9)
    from insbench import earth
    R_N, _ = earth.radii(36.0 * u.DEG)
    run = (0.5 * 10 + 10 * 1.0) * u.KNOT * 3600.0
    assert (x[-1, LAT] - x[0, LAT]) * R_N == pytest.approx(run, rel=1e-4)  # R_N varies along 28 km
    assert not scenario.loads(BASE).motion.moves and sc.motion.moves
    with pytest.raises(ScenarioError, match=r"motion: speed_segments.0: 0 kn to 30 kn "
                                            r"in 0.001 h accelerates at 4.29 m/s\^2"):
        scenario.loads(BASE + "motion: {speed_segments: [{type: accelerate, speed_kn: 30, duration_h: 0.001}]}\n")


def test_a_shortened_study_keeps_the_outages_it_still_holds():
    """``Scenario.with_navigation``: the DVL study (lock lost 12-13 h, and 10 min every 2 h
    from 1 h) cut to 3 h keeps the periodic losses and drops the window after its end, which
    a scenario written that way is refused for (the window would simulate nothing); cut to
    1 h, the periodic losses go too."""
    from insbench import scenario
    sc = scenario.load(Path(__file__).resolve().parents[2] / "scenarios/aided/dvl_24h_lock_loss.yaml")
    short = sc.with_navigation(3.0)
    o = short.aiding.dvl.outages
    assert short.navigation.duration_h == 3.0 and o.windows_h == [] and o.period_h == 2.0
    assert sc.aiding.dvl.outages.beyond(3.0).startswith("windows_h.0: the outage starts at 12 h")
    o = sc.with_navigation(1.0).aiding.dvl.outages
    assert o.windows_h == [] and o.period_h == 0.0 and o.beyond(1.0) is None
    assert sc.with_navigation(24.0) == sc
