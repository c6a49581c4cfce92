"""The panels a reviewer reads a verdict off, read back from the recordings: the outages
shaded on every error panel, the NIS histograms against the chi-square density, the
turntable's angles, the map only where the ship moves, north up on the error plane, the
scenario as written beside the expanded one (issue 35)."""

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from insbench import scenario, units as u
from insbench.outputs import recording
from insbench.runs import storage
from insbench.studies import study

from conftest import recorded_chunks, recorded_scalars
from insbench.truth import turntable

ROOT = Path(__file__).resolve().parents[2]


def _study(tmp, path, runs, **update):
    sc = scenario.load(ROOT / path)
    sc = sc.model_copy(update={k: getattr(sc, k).model_copy(update=v) for k, v in update.items()})
    sc = sc.with_analysis(runs=runs)
    s = study.run_scenario(sc, tmp / sc.name, workers=1, progress=False)
    return sc, tmp / sc.name, s


@pytest.fixture(scope="module")
def aided(tmp_path_factory):
    """The CI check study (GNSS at 0.2 Hz, an outage from 10 to 20 min), 8 runs."""
    return _study(tmp_path_factory.mktemp("aided"), "scenarios/aided/check_gnss_outage.yaml", 8)


def _static(chunks, column):
    (ch,) = [c for c in chunks if c.is_static and column in c.to_record_batch().schema.names]
    return ch.to_record_batch().column(column).to_pylist()[0]


def _views(path):
    """[(view class, its name)] of the recording's blueprint."""
    import rerun as rr
    reader = rr.chunk.RrdReader(str(path))
    out = []
    for ch in reader.stream(store=reader.blueprints()[0]):
        rb = ch.to_record_batch()
        if "ViewBlueprint:class_identifier" in rb.schema.names:
            names = (rb.column("ViewBlueprint:display_name").to_pylist()
                     if "ViewBlueprint:display_name" in rb.schema.names else [[None]] * rb.num_rows)
            for cls, name in zip(rb.column("ViewBlueprint:class_identifier").to_pylist(), names):
                out.append((cls[0], (name or [None])[0]))
    return out


def test_every_error_panel_shades_the_outage_to_its_end(aided):
    """Each error panel (and each bias panel) has its outage bar: 0 at the records inside
    the scenario's outage window and at the first record after it (the bar ends where the
    outage does, not a record early), a gap (NaN) everywhere else; the title says so."""
    sc, out, _ = aided
    ch = recorded_chunks(out / "recording.rrd")
    (start_h, end_h), = sc.aiding.gnss.outages.windows_h
    origins = [f"errors/{q}" for q, _, _ in recording.QUANTITIES] + [
        f"biases/{b}_{a}" for b in ("b_g", "b_a") for a in "xyz"]
    for origin in origins:
        t, v = recorded_scalars(ch[f"/{origin}/outage"])
        inside = (t >= start_h * 3600.0 - 1e-6) & (t < end_h * 3600.0 - 1e-6)
        after = np.r_[False, inside[:-1]] & ~inside
        assert inside.sum() >= 2, origin
        np.testing.assert_array_equal(v[inside | after, 0], 0.0)
        assert np.isnan(v[~(inside | after), 0]).all(), origin
        assert float(t[after][0]) == pytest.approx(end_h * 3600.0, abs=1e-6)  # records fall on it here
    titles = [n for c, n in _views(out / "recording.rrd") if c == "TimeSeries" and n.startswith("north error")]
    assert titles and "amber bar: aid outage" in titles[0]


def test_the_nis_histogram_is_the_runs_nis_against_the_chi_square_density(aided):
    """``nis/gnss``: every run's NIS at every record where GNSS measured, read here from the
    batch files, as a density over the summary's bins (count / (values x width)); beside it
    the chi-square density with 3 dof averaged over each bin, from the closed-form CDF
    F(x) = erf(sqrt(x/2)) - sqrt(2x/pi) exp(-x/2) (independent of scipy's).  The densities
    integrate to one less the share beyond the last bin."""
    from insbench.runs import summary as run_summary
    sc, out, _ = aided
    ch = recorded_chunks(out / "recording.rrd")
    files = sorted((out / "runs").glob("batch_*.npz"))
    nis = np.concatenate([storage.load_batch(f, sc.run_identity())["nis_gnss"].ravel() for f in files])
    nis = nis[np.isfinite(nis)]
    dof = 3
    edges = np.linspace(0.0, dof + run_summary.NIS_REACH * math.sqrt(2 * dof), run_summary.NIS_BINS + 1)
    width = edges[1] - edges[0]
    counts = np.histogram(nis, edges)[0]
    rec = _bar(ch["/nis/gnss"])
    np.testing.assert_allclose(rec["values"], counts / (len(nis) * width), rtol=1e-12)
    np.testing.assert_allclose(rec["abscissa"], 0.5 * (edges[1:] + edges[:-1]), rtol=1e-12)
    F = np.array([math.erf(math.sqrt(x / 2)) - math.sqrt(2 * x / math.pi) * math.exp(-x / 2) for x in edges])
    np.testing.assert_allclose(_bar(ch["/nis/gnss/chi2"])["values"], np.diff(F) / width, rtol=1e-9, atol=1e-15)
    beyond = np.count_nonzero(nis > edges[-1]) / len(nis)
    assert np.sum(rec["values"]) * width == pytest.approx(1.0 - beyond, rel=1e-12)
    assert len(rec["values"]) == run_summary.NIS_BINS
    assert any(c == "BarChart" and n.startswith(f"NIS gnss, density · dark: {len(nis)} values")
               for c, n in _views(out / "recording.rrd"))


def _bar(chunks):
    """A static BarChart's values and abscissa, as arrays."""
    out = {}
    for ch in chunks:
        rb = ch.to_record_batch()
        for col, key in (("BarChart:values", "values"), ("BarChart:abscissa", "abscissa")):
            if col in rb.schema.names:
                x = rb.column(col).to_pylist()[0][0]
                out[key] = np.asarray(x["buffer"] if isinstance(x, dict) and "buffer" in x else x, float).ravel()
    return out


def test_the_bias_panels_and_no_map_for_a_ship_at_the_quay(aided):
    """The filter estimates b_g and b_a: a bias panel per axis; the ship does not move, so
    the blueprint has no map (the error plane takes its room, titled north up)."""
    sc, out, _ = aided
    ch = recorded_chunks(out / "recording.rrd")
    for b in ("b_g", "b_a"):
        for a in "xyz":
            assert {f"/biases/{b}_{a}", f"/biases/{b}_{a}/filter", f"/biases/{b}_{a}/monte_carlo"} <= set(ch)
    views = _views(out / "recording.rrd")
    assert not any(c == "Map" for c, _ in views)
    assert any(c == "2D" and n.startswith("error plane, north up") for c, n in views)


def test_the_error_plane_has_north_up_and_east_right(aided):
    """The compass's north arrow points to -y (Rerun's 2-D y is down: up on the screen) and
    its east arrow to +x; a point's y is minus its north error (its x its east error)."""
    sc, out, _ = aided
    ch = recorded_chunks(out / "recording.rrd")
    arrows = _static(ch["/error_plane/compass"], "Arrows2D:vectors")
    labels = _static(ch["/error_plane/compass"], "Arrows2D:labels")
    north, east = (np.array(arrows[labels.index(k)]) for k in ("north", "east"))
    assert north[0] == 0.0 and north[1] < 0.0 and east[0] > 0.0 and east[1] == 0.0


def test_the_scenario_tab_holds_what_differs_from_the_defaults(aided):
    """``scenario``: the settings that differ from the defaults (the study's runs among
    them), read back as YAML equal to the model's non-default dump; ``scenario_expanded``:
    every setting."""
    sc, out, _ = aided
    ch = recorded_chunks(out / "recording.rrd")
    short = yaml.safe_load(_static(ch["/scenario"], "TextDocument:text")[0])
    full = yaml.safe_load(_static(ch["/scenario_expanded"], "TextDocument:text")[0])
    assert short == sc.model_dump(mode="json", exclude_defaults=True)
    assert full == sc.model_dump(mode="json")
    assert short["analysis"]["runs"] == 8 and short["imu"]["rate_hz"] == 10.0  # the file's, not 100
    assert "decimation_s" not in short.get("outputs", {})  # the file gives the default: left out
    assert len(yaml.safe_dump(short)) < len(yaml.safe_dump(full))


def test_the_turntable_angles_and_the_map_of_a_moving_ship(tmp_path):
    """A 16-position dual-axis table (2 runs, 2 h): ``turntable`` holds the outer and inner
    angles [deg] wrapped to [-45, 315), equal to the schedule's; in the middle of each dwell
    they are the positions of ``turntable.dual_axis_positions(16)`` in its order (the first
    ones the scheduled time reaches).  Row 4 (10 kn): the blueprint has its map."""
    sc, out, _ = _study(tmp_path, "scenarios/rotation/row1_dual_16pos.yaml", 2,
                        imu={"rate_hz": 10.0}, navigation={"duration_h": 2.0},
                        alignment={"duration_h": 0.25})
    ch = recorded_chunks(out / "recording.rrd")
    t, v = recorded_scalars(ch["/turntable"])
    table = sc.table_schedule()
    t0 = sc.alignment.duration_h * u.HOUR
    want = (np.degrees(table.angles(t + t0)[0]) + 45.0) % 360.0 - 45.0
    np.testing.assert_allclose(v, want, atol=1e-9)
    assert t[0] == pytest.approx(table.start - t0) and t[-1] <= sc.navigate_s
    dwell = sc.turntable.dwell_s
    positions = np.degrees(turntable.dual_axis_positions(16)) % 360.0
    # the table's first dwell starts at its start; find each dwell's middle from the angles
    still = np.r_[False, np.abs(np.diff(v[:, 0])) + np.abs(np.diff(v[:, 1])) < 1e-9]
    seen = []
    for k in np.flatnonzero(still):
        pos = tuple(np.round(v[k] % 360.0, 6))
        if not seen or seen[-1] != pos:
            seen.append(pos)
    assert len(seen) >= 5 and dwell > 0
    np.testing.assert_allclose(np.array(seen[:len(positions)]), positions[:len(seen)], atol=1e-6)
    assert any(c == "TimeSeries" and n.startswith("turntable angles") for c, n in _views(out / "recording.rrd"))
    assert not any(c == "Map" for c, _ in _views(out / "recording.rrd"))
    sc4, out4, _ = _study(tmp_path, "scenarios/table4/row4_10kn_turn_360_per_24h.yaml", 2,
                          imu={"rate_hz": 10.0}, navigation={"duration_h": 1.0},
                          alignment={"duration_h": 0.25})
    assert any(c == "Map" for c, _ in _views(out4 / "recording.rrd"))


def test_compare_overlays_the_filters_in_one_recording(tmp_path):
    """``compare`` of eskf and ekf on the same 4 runs writes ``compare.rrd``: per navigation
    error the covariance's sigma and each filter's Monte-Carlo RMS in its own colour, equal
    to that filter's envelopes.parquet; each filter's ANEES with its expected value; the
    comparison's table as the verdict panel."""
    import pandas as pd
    from insbench.studies import compare
    sc = scenario.load(ROOT / "scenarios/aided/check_gnss_outage.yaml").with_analysis(runs=4)
    table = compare.compare(sc, ["eskf", "ekf"], tmp_path / "c", workers=1, progress=False)
    ch = recorded_chunks(table["recording"])
    assert _static(ch["/verdict"], "TextDocument:text")[0] == compare.markdown(table)
    colours = []
    for k, row in enumerate(table["filters"], start=1):
        env = pd.read_parquet(Path(row["results"]) / "envelopes.parquet")
        for q in ("north", "radial"):
            (entity,) = [e for e, cs in ch.items() if e.startswith(f"/errors/{q}/")
                         and _static(cs, "SeriesLines:names")[0] == f"{row['filter']}: RMS over 4 runs [m]"]
            _, v = recorded_scalars(ch[entity])
            np.testing.assert_allclose(v[:, 0], env.loc[env["series"] == q, "rms"].to_numpy(), rtol=1e-12)
            if q == "north":
                colours.append(_static(ch[entity], "SeriesLines:colors")[0])
    assert colours[0] != colours[1]
    names = [_static(cs, "SeriesLines:names")[0] for e, cs in ch.items() if e.startswith("/consistency/nees_navigation/")]
    dof = study.consistency_bands(sc, 4)["nees_navigation"][2]  # the judged errors' count
    assert names == ["eskf: ANEES, mean over 4 runs", "ekf: ANEES, mean over 4 runs", f"expected: {dof} (the dof)"]


@pytest.mark.parametrize("values, nonnegative, panels, expected", [
    ([[0.3, -899.0]], False, 3, (-1050.0, 1050.0)),     # 9x its power of ten: the next power
    ([[6.0e3]], False, 3, None),                         # 6x in a column of three: labelled
    ([[6.0e3]], False, 5, (-1.05e4, 1.05e4)),            # ... but crowded in one of five
    ([[650.0, np.nan]], True, 2, None),                  # 6.5x in a column of two: labelled
    ([[750.0, np.nan]], True, 3, (-31.5, 1050.0)),       # NaN ignored; nonnegative from below 0
    ([[7.0]], False, 3, None),                           # exactly the threshold: left alone
    ([[0.0, np.nan]], False, 3, None),                   # nothing to draw
    ([[8e-6]], False, 3, (-1.05e-5, 1.05e-5)),
])
def test_a_crowded_axis_gets_the_next_power_of_ten(values, nonnegative, panels, expected):
    """The viewer labels a vertical axis at powers of ten and hides a crowded step: a reach
    H above ``CROWDED_PANELS`` / panels times its power of ten 10^k (only 0 would be
    labelled) gets the range +-1.05 x 10^(k+1), so that -10^(k+1), 0, 10^(k+1) are; else
    the viewer's own range."""
    got = recording.readable_range(values, nonnegative, panels)
    if expected is None:
        assert got is None
    else:
        np.testing.assert_allclose(got, expected, rtol=1e-12)


def _axis_ranges(path):
    """{panel origin: its vertical range} of the views the blueprint gives one."""
    import rerun as rr
    reader = rr.chunk.RrdReader(str(path))
    origins, ranges = {}, {}
    for ch in reader.stream(store=reader.blueprints()[0]):
        rb = ch.to_record_batch()
        if "ViewBlueprint:space_origin" in rb.schema.names:
            origins[ch.entity_path] = rb.column("ViewBlueprint:space_origin").to_pylist()[-1][0]
        if "ScalarAxis:range" in rb.schema.names:
            ranges[ch.entity_path.rsplit("/", 1)[0]] = rb.column("ScalarAxis:range").to_pylist()[-1][0]
    return {origins[v]: r for v, r in ranges.items() if v in origins}


def test_the_aided_error_panels_have_readable_ranges(aided):
    """In the aided study's recording each error panel's range is ``readable_range`` of what
    it draws (the covariance's 3 sigma, the Monte-Carlo's mean +- 3 std, the runs), read back
    from the recording itself; a panel the viewer labels well has none (some panel of this
    study is crowded)."""
    sc, out, _ = aided
    ch = recorded_chunks(out / "recording.rrd")
    ranges = _axis_ranges(out / "recording.rrd")
    for q in ("north", "east", "v_N", "phi_D"):
        drawn = [recorded_scalars(ch[f"/errors/{q}/covariance"])[1][:, 2:], recorded_scalars(ch[f"/errors/{q}/monte_carlo"])[1],
                 recorded_scalars(ch[f"/errors/{q}"])[1]]
        want = recording.readable_range(drawn, panels=3 if q in ("north", "east") else 5)
        if want is None:
            assert f"errors/{q}" not in ranges, q
        else:
            np.testing.assert_allclose(ranges[f"errors/{q}"], want, rtol=1e-6)
    assert ranges, "no panel given a range: the study no longer tests the positive case"
