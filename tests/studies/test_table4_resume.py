"""A resumed ``table4`` computes no covariance twice: each row's covariance analysis is
cached in its results folder under its identity (``cache.key``: the run
identity, the alignment model, insbench's sources) and read back exactly."""

import numpy as np

from insbench.studies import covariance_cache as cache
from insbench.studies import table4

from conftest import tiny_scenario


def _cut_to_one_tiny_row(tmp_path, monkeypatch):
    """Table 4 cut to row 1, whose scenario is a tiny study (2 h, 10 Hz, 3 runs), with every
    covariance analysis table4 makes counted."""
    sc, _ = tiny_scenario(tmp_path, runs=3, nav_h=2.0, rate=10.0, batch=None)
    monkeypatch.setattr(table4, "table4_scenarios", lambda: [(1, sc)])
    made = []
    real = table4.covariance_trms

    def counted(s, *a, **k):
        made.append(s.errors.set)
        return real(s, *a, **k)
    monkeypatch.setattr(table4, "covariance_trms", counted)
    return sc, made


def test_a_resumed_table4_computes_no_covariance_twice(tmp_path, monkeypatch):
    """table4 run twice into the same folders (the second as after an interruption of the
    first once its Monte-Carlo was whole): the first computes each error set's covariance
    once, the second none, and writes the same table, byte for byte."""
    sc, made = _cut_to_one_tiny_row(tmp_path, monkeypatch)
    out, rep = tmp_path / "results", tmp_path / "reports"
    kw = dict(runs=3, out=str(out), reports=str(rep), workers=1, progress=False, figures=False)
    first = table4.table4(**kw)
    assert sorted(made) == sorted(table4.ERROR_SETS)
    table = (rep / "table4.csv").read_bytes()
    for which in table4.ERROR_SETS:
        assert (out / f"row1_{which}" / cache.FILE).is_file()
    made.clear()
    for which in table4.ERROR_SETS:
        (out / f"row1_{which}" / "recording.rrd").unlink()
    second = table4.table4(**kw)
    assert made == []
    assert second == first and (rep / "table4.csv").read_bytes() == table
    # each row's recording, made again from the cache: its verdict and its alignment panels
    import json
    import rerun as rr
    for which in table4.ERROR_SETS:
        row = out / f"row1_{which}"
        verdict = json.loads((row / "summary.json").read_text())["verdict"]
        assert verdict["runs"] == 3 and verdict["scenario"] == sc.with_errors_set(which).name
        paths = {c.entity_path for c in rr.chunk.RrdReader(str(row / "recording.rrd")).stream()}
        assert {"/verdict", "/alignment/phi_N/filter", "/alignment/phi_N/true", "/errors/north"} <= paths


def test_the_cached_covariance_is_the_computed_one_and_only_under_its_key(tmp_path, monkeypatch):
    """The covariance read back equals the one computed, array for array, exactly; under
    another key (another scenario, another insbench) or from a damaged file it is not read
    (None: computed again)."""
    sc, _ = tiny_scenario(tmp_path, runs=3, nav_h=2.0, rate=10.0, batch=None)
    _, cres, seq = table4.covariance_trms(sc)
    key = cache.key(sc)
    cache.save(tmp_path, key, cres, seq)
    back, aligned = cache.load(tmp_path, key)
    for name in ("t", "P_ne", "var_v", "var_phi"):
        assert np.array_equal(getattr(back, name), getattr(cres, name)), name
    for name in ("t", "attitude_sigma", "true_attitude_sigma"):  # what the row's recording draws
        assert np.array_equal(getattr(aligned, name), getattr(seq, name)), name
    assert back.layout == cres.layout and back.trms == cres.trms
    assert sorted(back.P_full) == sorted(cres.P_full)
    assert all(np.array_equal(back.P_full[t], cres.P_full[t]) for t in cres.P_full)
    assert cache.key(sc.with_analysis(seed=sc.analysis.seed + 1)) != key
    assert cache.key(sc.with_analysis(runs=7)) == key  # (the run count changes no number)
    assert cache.key(sc, alignment="independent") != key
    with monkeypatch.context() as m:  # an edited insbench: its sources' digest is another
        m.setattr(cache, "sources_sha256", lambda: "0" * 64)
        assert cache.key(sc) != key
    assert cache.load(tmp_path, "another key") is None
    path = tmp_path / cache.FILE
    path.write_bytes(path.read_bytes()[:200])
    assert cache.load(tmp_path, key) is None


def test_a_series_of_steps_counts_them_and_says_the_time_left(monkeypatch, capsys):
    """``progress.Series``: each step numbered k/N, and after it the others' time at the mean
    of those done (a clock that moves 10 s, then 30 s: about 2 x 10 s left, then 1 x 20 s);
    the Monte-Carlo's lines off a terminal say the time left at the mean rate so far."""
    from insbench.runs import progress
    clock = iter([0.0, 10.0, 10.0, 40.0, 40.0, 45.0])
    monkeypatch.setattr(progress.time, "perf_counter", lambda: next(clock))
    progress.enable(True)
    try:
        series = progress.Series(3)
        for what in ("a", "b", "c"):
            with series.step(f"covariance analysis of {what}"):
                pass
        lines = capsys.readouterr().err.strip().splitlines()
        assert lines == ["insbench: covariance analysis of a (1/3) ...",
                         "insbench: covariance analysis of a (1/3): done in 10.0 s; about 20.0 s left",
                         "insbench: covariance analysis of b (2/3) ...",
                         "insbench: covariance analysis of b (2/3): done in 30.0 s; about 20.0 s left",
                         "insbench: covariance analysis of c (3/3) ...",
                         "insbench: covariance analysis of c (3/3): done in 5.0 s"]
        clock = iter([0.0, 4.0, 40.0])
        monkeypatch.setattr(progress.time, "perf_counter", lambda: next(clock))
        bar = progress._Lines(10, "Monte-Carlo")
        bar.update(2)
        bar.update(8)
        lines = capsys.readouterr().err.strip().splitlines()
        assert lines == ["insbench: Monte-Carlo: 10 runs ...",
                         "insbench: Monte-Carlo: 2/10 runs, 4.0 s, about 16.0 s left",
                         "insbench: Monte-Carlo: 10/10 runs, 40.0 s"]
    finally:
        progress.enable(False)
