"""Recordings read back with rerun's own reader: entities, row counts and values."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from insbench import scenario, units as u
from insbench.analysis import metrics
from insbench.estimation import errormodel
from insbench.outputs import recording
from insbench.runs import montecarlo, storage, summary as run_summary
from insbench.studies import study

from conftest import recorded_chunks, recorded_scalars

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    d = tmp_path_factory.mktemp("rec")
    sc = scenario.load(ROOT / "scenarios/table4/row3_turn90_every_2h.yaml")
    sc = sc.model_copy(update={
        "imu": sc.imu.model_copy(update={"rate_hz": 10.0}),
        "navigation": sc.navigation.model_copy(update={"duration_h": 2.0}),
        "alignment": sc.alignment.model_copy(update={"duration_h": 0.25}),
        "analysis": sc.analysis.model_copy(update={"runs": run_summary.FEW_RUNS}),
    })  # the fewest runs that draw the percentiles
    mc = montecarlo.simulate(sc, d / "out", workers=1, batch_size=5, progress=False)
    # the raw batch files, read independently of the summary the recording is drawn from
    files = sorted((d / "out" / "runs").glob("batch_*.npz"))
    results = [storage.load_batch(f, sc.run_identity()) for f in files]
    trms, cres, seq = study.covariance_trms(sc)
    summary = study._summary(sc, trms, study.index_trms(sc))
    path = recording.write(d / "r.rrd", sc, summary, mc, cres, seq, study.trms_curves(sc, cres, mc),
                           shown=3)
    return path, sc, results, cres, seq


def test_entities_present(written):
    path, *_ = written
    paths = set(recorded_chunks(path))
    for p in ["/verdict", "/scenario", "/summary", "/phase", "/map/truth", "/map/ship", "/map/runs/0",
              "/error_plane/covariance", "/error_plane/runs", "/trms", "/errors/north", "/errors/north/covariance",
              "/errors/north/monte_carlo", "/errors/phi_D", "/alignment/phi_D",
              "/alignment/phi_D/filter"]:
        assert p in paths, p


def test_below_ten_runs_the_runs_are_drawn_and_no_percentile(written, tmp_path):
    """The same study with one run fewer than ``runs.summary.FEW_RUNS``: the summary keeps
    every run to be drawn, the recording draws each of them and no percentile series (a
    percentile of 9 runs is one of them), the mean stays; with the threshold's count (the
    module's recording) every percentile of the scenario is drawn."""
    path, sc, *_ = written
    n = run_summary.FEW_RUNS - 1
    few = sc.with_analysis(runs=n)
    mc = montecarlo.simulate(few, tmp_path / "out", workers=1, batch_size=n, progress=False)
    trms, cres, seq = study.covariance_trms(few)
    small = recording.write(tmp_path / "few.rrd", few, study._summary(few, trms, None), mc, cres, seq)
    for rrd, pct in ((small, []), (path, sc.analysis.percentiles)):
        ch = recorded_chunks(rrd)
        for q in ("north", "east", "radial", "phi_D"):
            names = _lines(ch[f"/errors/{q}/monte_carlo"])["names"]
            assert [x for x in names if x.startswith("p")] == [f"p{p:g} over {sc.analysis.runs} runs"
                                                                for p in pct], names
            assert names[0].startswith("mean over")
    assert len(_lines(recorded_chunks(small)["/errors/north"])["names"]) == n  # every run drawn


def test_the_verdict_panel_says_who_and_the_trms(written):
    """The recording's verdict panel (``studies.verdict``, drawn by
    ``reports.verdict_markdown``) names the scenario, the filter and how it navigates, the
    runs and the seed, and gives the covariance's TRMS of the study in nmi; no check was
    made, and it says so."""
    import rerun as rr
    path, sc, _, cres, _ = written
    (ch,) = [c for c in rr.chunk.RrdReader(str(path)).stream() if c.entity_path == "/verdict"]
    text = ch.to_record_batch().column("TextDocument:text").to_pylist()[0][0]
    assert text.startswith(f"# verdict: {sc.name}")
    assert f"- **filter**: {sc.filter_name} (model at its own estimate), free inertial after the alignment" in text
    assert f"(seed {sc.analysis.seed})" in text
    assert f"covariance {cres.trms / u.NMI:.4f} nmi" in text and "not judged" in text


def test_values_equal_the_computed_results(written):
    path, sc, results, cres, seq = written
    ch = recorded_chunks(path)
    # covariance bounds: +1 sigma north every outputs.decimation_s (and at the end), not at
    # every covariance step
    t, v = recorded_scalars(ch["/errors/north/covariance"])
    keep = recording.logged_epochs(cres.t, sc.outputs.decimation_s)
    assert sc.outputs.decimation_s > sc.analysis.covariance_step_s and len(t) < len(cres.t)
    np.testing.assert_allclose(np.diff(t)[:-1], sc.outputs.decimation_s, atol=1e-6)
    t0 = sc.alignment_config().duration  # the timeline counts from the end of the alignment
    np.testing.assert_allclose(t, cres.t[keep] - t0, atol=1e-6)
    np.testing.assert_allclose(v[:, 0], cres.sigma["north"][keep], rtol=1e-12)
    np.testing.assert_allclose(v[:, 3], -3 * cres.sigma["north"][keep], rtol=1e-12)
    # shown runs: exactly the Monte-Carlo records
    t, v = recorded_scalars(ch["/errors/east"])
    assert v.shape == (len(results[0]["t"]), 3)
    np.testing.assert_array_equal(v[:, 0], results[0]["east"][0])
    # Monte-Carlo envelope: the mean over all runs
    _, v = recorded_scalars(ch["/errors/radial/monte_carlo"])
    allr = np.concatenate([r["radial"] for r in results])
    assert len(allr) == sc.analysis.runs and len(results) == 2  # two batch files
    np.testing.assert_allclose(v[:, 0], allr.mean(axis=0), rtol=1e-12)
    for i, p in enumerate(sc.analysis.percentiles):  # radial: the mean, then the percentiles
        np.testing.assert_allclose(v[:, 1 + i], np.percentile(allr, p, axis=0), rtol=1e-12)
    _, v = recorded_scalars(ch["/errors/north/monte_carlo"])
    alln = np.concatenate([r["north"] for r in results])
    np.testing.assert_allclose(v[:, 1], alln.mean(axis=0) + 3 * alln.std(axis=0, ddof=1), rtol=1e-12)
    # attitude in micro-radians
    _, v = recorded_scalars(ch["/errors/phi_D"])
    np.testing.assert_allclose(v[:, 0], results[0]["phi_D"][0] / u.URAD, rtol=1e-12)
    # the ensemble TRMS curve of the Monte-Carlo, on the covariance epochs
    t, v = recorded_scalars(ch["/trms"])
    n = np.concatenate([r["north"] for r in results])
    e = np.concatenate([r["east"] for r in results])
    want = np.sqrt(np.mean(metrics.trms_curve(n, e) ** 2, axis=0))
    np.testing.assert_allclose(v[:, 1], np.interp(cres.t[keep], results[0]["t"] + sc.alignment_config().duration,
                                                  want) / u.NMI, rtol=1e-12)
    # TRMS curve of the covariance, in nmi
    t, v = recorded_scalars(ch["/trms"])
    want = metrics.covariance_trms_curve(cres.P_ne[:, 0, 0], cres.P_ne[:, 1, 1])[keep] / u.NMI
    np.testing.assert_allclose(v[:, 0], want, rtol=1e-12)
    # alignment: the filter's own sigma and the true error's, at every update [µrad]
    t, v = recorded_scalars(ch["/alignment/phi_N/filter"])
    np.testing.assert_allclose(v[:, 0], np.sqrt(seq.P_f[:, errormodel.PHIN, errormodel.PHIN]) / u.URAD,
                               rtol=1e-12)
    t, v = recorded_scalars(ch["/alignment/phi_N/true"])
    np.testing.assert_allclose(v[:, 0], np.sqrt(seq.P_true[:, errormodel.PHIN, errormodel.PHIN]) / u.URAD,
                               rtol=1e-12)
    # one timeline only, no log time
    for chunks in ch.values():
        for c in chunks:
            assert set(c.timeline_names) <= {recording.TIMELINE}


def test_rerun_verifies_the_file(written):
    path, *_ = written
    exe = Path(sys.executable).with_name("rerun")
    r = subprocess.run([str(exe), "rrd", "verify", str(path)], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 0, r.stderr


def _lines(chunks):
    """{field: list} of an entity's static SeriesLines (names, colors, widths)."""
    out = {}
    for c in chunks:
        if c.is_static:
            rb = c.to_record_batch()
            for f in ("names", "colors", "widths"):
                if f"SeriesLines:{f}" in rb.schema.names:
                    out[f] = rb.column(f"SeriesLines:{f}").to_pylist()[-1]
    return out


def test_every_series_has_its_colour_width_and_name_and_no_radial_bound_is_negative(written):
    """Each series entity names, colours and widths every one of its series (``STYLE`` by
    kind: the covariance's bounds are not the runs' colour); the radial error's entities hold
    no negative value; the alignment draws both sigmas, the filter's own and the true error's,
    and the true one is the larger where the paper's filter leaves the accelerometer biases
    out (the tilt)."""
    path, sc, results, cres, seq = written
    ch = recorded_chunks(path)
    series = [e for e, cs in ch.items() if any(not c.is_static for c in cs)
              and any("SeriesLines:names" in c.to_record_batch().schema.names for c in cs if c.is_static)]
    assert len(series) > 20
    for e in series:
        lines = _lines(ch[e])
        _, v = recorded_scalars(ch[e])
        assert {"names", "colors", "widths"} <= set(lines), e
        assert len(lines["names"]) == len(lines["colors"]) == len(lines["widths"]) == v.shape[1], e
    assert _lines(ch["/errors/north/covariance"])["colors"][0] != _lines(ch["/errors/north"])["colors"][0]
    for e in ("/errors/radial/covariance", "/errors/radial/monte_carlo", "/errors/radial"):
        _, v = recorded_scalars(ch[e])
        assert np.all(v >= 0.0), e
    for a in "NE":
        _, f = recorded_scalars(ch[f"/alignment/phi_{a}/filter"])
        _, t = recorded_scalars(ch[f"/alignment/phi_{a}/true"])
        assert t[-1, 0] > 3 * f[-1, 0], (a, t[-1, 0], f[-1, 0])


def test_one_time_origin_and_the_error_plane(written, tmp_path):
    """The recording's timeline, envelopes.parquet and the covariance all count from the end
    of the alignment (the alignment at negative times).  The error plane's ellipses are the
    covariance's: every 1-sigma point x = (east, north) has x' P^-1 x = 1 (3 sigma: 9), at
    the epochs of ``PLANE_EVERY_S``; its run points are the shown runs' errors there.
    envelopes.parquet says each series' unit."""
    import pandas as pd
    path, sc, results, cres, seq = written
    ch = recorded_chunks(path)
    t0 = sc.alignment_config().duration
    t, _ = recorded_scalars(ch["/errors/north/monte_carlo"])
    env = pd.read_parquet(Path(path).parent / "out" / "envelopes.parquet")
    np.testing.assert_allclose(t, env.loc[env["series"] == "north", "t_h"].to_numpy() * 3600.0, atol=1e-6)
    assert set(env["unit"]) >= {"m", "mps", "rad"}
    assert env.loc[env["series"] == "phi_N", "unit"].unique().tolist() == ["rad"]
    ta, _ = recorded_scalars(ch["/alignment/phi_N/filter"])
    assert ta[0] < 0 and ta[-1] == pytest.approx(0.0, abs=1e-6) and ta[0] >= -t0
    # the ellipses, read back
    rows = [c.to_record_batch() for c in ch["/error_plane/covariance"] if not c.is_static]
    times = np.concatenate([np.asarray(rb.column(recording.TIMELINE).to_numpy(zero_copy_only=False),
                                       dtype="timedelta64[ns]").astype(np.int64) / 1e9 for rb in rows])
    strips = [s for rb in rows for s in rb.column("LineStrips2D:strips").to_pylist()]
    want = np.unique(np.r_[np.arange(0.0, sc.navigate_s, recording.PLANE_EVERY_S), sc.navigate_s])
    np.testing.assert_allclose(np.sort(times), want, atol=1e-6)
    for ti, pair in zip(times, strips):
        P = cres.P_ne[np.argmin(np.abs(cres.t - t0 - ti)), :2, :2]
        if ti == 0.0:
            continue  # the covariance starts at the alignment's: fine
        for k, strip in zip((1.0, 3.0), pair):
            x = np.array(strip)
            ne = np.column_stack([-x[:, 1], x[:, 0]])
            # Rerun stores 2-D positions as float32 (relative 6e-8 each): 1e-6 on the quadratic form
            np.testing.assert_allclose(np.einsum("ij,jk,ik->i", ne, np.linalg.inv(P), ne), k * k, rtol=1e-6)
    rows = [c.to_record_batch() for c in ch["/error_plane/runs"] if not c.is_static]
    pts = [np.array(p) for rb in rows for p in rb.column("Points2D:positions").to_pylist()]
    last = pts[-1]  # at the end: the shown runs' (east, -north)
    np.testing.assert_allclose(last[:, 0], results[0]["east"][:3, -1], rtol=1e-6)  # float32
    np.testing.assert_allclose(last[:, 1], -results[0]["north"][:3, -1], rtol=1e-6)


def test_map_zoom_holds_the_track():
    """At zoom z a 256-pixel tile spans 360 / 2^z deg, so the 400-pixel view spans
    360 / 2^z x 400 / 256 deg: for north-south and east-west tracks of 1 km to 500 km it
    holds the track with a margin (1.2 to 1.4 x its span; east-west spans shrink by cos L);
    a ship that never moves (a single point) gets a finite zoom, at most 19."""
    lat0, lon0 = np.radians(36.0), np.radians(127.0)
    for km in (1.0, 20.0, 500.0):
        d = km / 6371.0
        for lat, lon, span in (([lat0, lat0 + d], [lon0, lon0], d),
                               ([lat0, lat0], [lon0, lon0 + d / np.cos(lat0)], d)):
            view = np.radians(360.0 / 2 ** recording.map_zoom(np.array(lat), np.array(lon)) * 400.0 / 256.0)
            assert 1.2 * span < view < 1.4 * span, (km, view / span)
    z = recording.map_zoom(np.array([lat0]), np.array([lon0]))
    assert np.isfinite(z) and z <= 19.0


@pytest.mark.parametrize("half, bar", [(4400.0, 1000.0), (900.0, 200.0), (21.0, 5.0), (1.0, 0.2)])
def test_scale_bar_is_a_round_length_of_about_a_quarter(half, bar):
    assert recording.scale_bar(half) == pytest.approx(bar)
