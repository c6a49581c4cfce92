"""What happens after the Monte-Carlo: the recording of ``insbench run`` (written, verified
by rerun's own tools, rebuilt alone by ``insbench record``), and failures of that step,
which must keep the finished results and say in one line how to rebuild the output.

Part of the CI smoke check on the newest dependency versions the bounds allow (with
``test_recording.py``): every rerun-sdk call insbench makes runs here in strict mode.
"""

from pathlib import Path
import subprocess
import sys

import numpy as np
import pandas as pd

from conftest import cli_in_process, tiny_scenario
from insbench.outputs import recording
from insbench.runs import montecarlo

ROOT = Path(__file__).resolve().parents[2]
RUNS = 3


def _cli(*args):
    """The command line in this process (``conftest.cli_in_process``): these tests judge its
    exit status, its messages and what it leaves on disk, not the process."""
    return cli_in_process(*args)


def _tiny(tmp_path):
    return tiny_scenario(tmp_path, runs=RUNS, nav_h=2.0, rate=10.0, batch=2)


def _results_complete(out, runs=RUNS):
    """The Monte-Carlo results of a run are all there and whole."""
    assert pd.read_parquet(out / "runs.parquet")["run"].tolist() == list(range(runs))
    env = pd.read_parquet(out / "envelopes.parquet")
    assert env["mean"].notna().all() and len(env) > 0
    assert (out / "summary.json").is_file() and (out / "scenario.yaml").is_file()


def _series(path, entity):
    """Scalars of one entity of a recording, read back with rerun's reader, in time order."""
    import rerun as rr
    t, v = [], []
    for ch in rr.chunk.RrdReader(str(path)).stream():
        if ch.entity_path != entity or ch.is_static:
            continue
        rb = ch.to_record_batch()
        t.append(np.asarray(rb.column(recording.TIMELINE).to_numpy(zero_copy_only=False),
                            dtype="timedelta64[ns]").astype(np.int64))
        v.append(np.array(rb.column("Scalars:scalars").to_pylist()))
    order = np.argsort(np.concatenate(t), kind="stable")
    return np.concatenate(t)[order], np.concatenate(v)[order]


def test_run_writes_a_verified_recording_that_record_rebuilds(tmp_path):
    sc, path = _tiny(tmp_path)
    out = tmp_path / "out"
    r = _cli("run", str(path), "--out", str(out), "--quiet", "--workers", "1")
    assert r.returncode == 0, r.stderr
    _results_complete(out)
    rrd = out / "recording.rrd"
    rerun_exe = Path(sys.executable).with_name("rerun")
    v = subprocess.run([str(rerun_exe), "rrd", "verify", str(rrd)], capture_output=True, text=True,
                       timeout=120)
    assert v.returncode == 0, v.stderr
    first = _series(rrd, "/errors/north")
    assert first[1].shape[1] == RUNS  # every run shown (fewer than runs.summary.FEW_RUNS: all kept)
    before = {f: (out / f).read_bytes() for f in ("runs.parquet", "envelopes.parquet")}
    rrd.unlink()
    r = _cli("record", str(out))
    assert r.returncode == 0 and str(rrd) in r.stdout, r.stderr
    again = _series(rrd, "/errors/north")
    np.testing.assert_array_equal(again[0], first[0])
    np.testing.assert_array_equal(again[1], first[1])
    # the rebuild reads the results; it does not touch them
    assert before == {f: (out / f).read_bytes() for f in before}


def test_failed_recording_keeps_the_results_and_says_how_to_rebuild(tmp_path):
    """A real failure (the recording's path is taken by a directory), through the CLI."""
    sc, path = _tiny(tmp_path)
    out = tmp_path / "out"
    (out / "recording.rrd").mkdir(parents=True)
    r = _cli("run", str(path), "--out", str(out), "--quiet", "--workers", "1")
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 4, r.stderr
    assert len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    assert "writing the recording failed" in lines[0] and f"insbench record {out}" in lines[0]
    _results_complete(out)
    assert not list(out.glob(".recording.rrd.tmp*"))  # no temporary file left behind
    assert "Traceback" in (out / "recording-error.txt").read_text()
    # the same command resumes: nothing is simulated again, the same failure is reported
    batches = {f.name: f.stat().st_mtime_ns for f in (out / "runs").glob("batch_*.npz")}
    assert _cli("run", str(path), "--out", str(out), "--quiet", "--workers", "1").returncode == 4
    assert batches == {f.name: f.stat().st_mtime_ns for f in (out / "runs").glob("batch_*.npz")}
    # with the cause removed, the recording alone is rebuilt from the kept results
    (out / "recording.rrd").rmdir()
    r = _cli("record", str(out))
    assert r.returncode == 0, r.stderr
    assert (out / "recording.rrd").is_file()


def test_rerun_api_error_in_the_recording_step_is_one_line(tmp_path, monkeypatch, capsys):
    """The failure of this issue (an argument the installed rerun-sdk rejects), injected into
    the recording step of ``insbench run`` in-process: exit 4, one line, results kept."""
    from insbench import cli
    from insbench.outputs import recording

    def broken(*a, **k):
        raise TypeError("TimePanel.__init__() got an unexpected keyword argument 'play_state'")
    monkeypatch.setattr(recording, "blueprint", broken)
    sc, path = _tiny(tmp_path)
    out = tmp_path / "out"
    code = cli.main(["run", str(path), "--out", str(out), "--quiet", "--workers", "1"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 4
    assert len(err) == 1 and "TypeError" in err[0] and "play_state" in err[0], err
    assert f"insbench record {out}" in err[0]
    _results_complete(out)
    assert not (out / "recording.rrd").exists() and not list(out.glob(".recording.rrd.tmp*"))


def test_record_refuses_incomplete_results(tmp_path):
    """``insbench record`` of a folder missing a batch, and of one whose batch is damaged:
    exit 2, one line with the runs there and how to complete them, and not a byte written
    (the folder compared before and after, hidden files included: no lock file left)."""
    sc, path = _tiny(tmp_path)
    out = tmp_path / "out"
    assert _cli("run", str(path), "--out", str(out), "--quiet", "--workers", "1",
                "--no-recording").returncode == 0
    assert not (out / "recording.rrd").exists()
    for damage in _spoiled(out):
        before = _tree(tmp_path)
        r = _cli("record", str(out))
        assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
        assert f"2 of {RUNS} runs" in r.stderr and "insbench run" in r.stderr
        assert _tree(tmp_path) == before, damage
    r = _cli("record", str(tmp_path / "nothing"))
    assert r.returncode == 2 and "no results here" in r.stderr, r.stderr


def test_a_report_folder_that_cannot_be_written_is_refused_before_the_work(tmp_path):
    """``insbench report`` told a ``--reports`` that is a file: refused in one line, exit 2,
    before any covariance is computed (no step line, even without --quiet)."""
    blocked = tmp_path / "reports"
    blocked.write_text("a file where the reports directory should be")
    r = _cli("report", "--results", str(tmp_path / "results"), "--reports", str(blocked))
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    assert "--reports" in lines[0] and "is not a directory" in lines[0], lines[0]
    assert blocked.read_text().startswith("a file")


def test_failed_report_says_how_to_rebuild(tmp_path, monkeypatch):
    """Writing the report fails after the covariances (the figures' writer raises ENOSPC):
    one line, exit 4, naming the command that rebuilds it; without --quiet the steps done
    before say so (the drawing begun) and the failure is the last line.  Table 4 cut to its row 1 (both error
    sets, the real covariance analysis): what is judged is the failure's report."""
    from insbench.studies import table4
    row1 = table4.table4_scenarios()[:1]
    monkeypatch.setattr(table4, "table4_scenarios", lambda: row1)

    def disk_full(*args):
        raise OSError(28, "No space left on device")
    monkeypatch.setattr(table4, "_draw", disk_full)
    reports = tmp_path / "reports"
    for quiet in (("--quiet",), ()):
        r = _cli("report", "--results", str(tmp_path / "results"), "--reports", str(reports), *quiet)
        lines = r.stderr.strip().splitlines()
        assert r.returncode == 4 and "Traceback" not in r.stderr, r.stderr
        assert lines[-1].startswith("insbench report: error: writing the report failed"), lines[-1]
        assert "No space left on device" in lines[-1] and "insbench report" in lines[-1]
        if quiet:
            assert len(lines) == 1, lines
        else:  # each row's two lines (begun, done), then the drawing begun
            assert len(lines) == 6 and lines[4].startswith("insbench: figures and table in"), lines
            assert all(line.startswith("insbench: covariance analysis of Table 4 row 1") for line in lines[:4])


def test_report_refuses_a_row_whose_runs_are_not_all_there(tmp_path, monkeypatch):
    """``insbench report`` of Table 4 results (cut to row 1; each error set's folder holds a
    tiny study's runs, which the report reads as the row's) with a batch missing or damaged in
    one row: exit 2, one line naming that row's folder and the command that completes it,
    and not a byte written anywhere (an interrupted ``table4`` is not reported as a table
    of fewer runs)."""
    from insbench.studies import table4
    row1 = table4.table4_scenarios()[:1]
    monkeypatch.setattr(table4, "table4_scenarios", lambda: row1)
    sc, _ = _tiny(tmp_path)
    results = tmp_path / "results"
    for which in table4.ERROR_SETS:
        montecarlo.simulate(sc, results / f"row1_{which}", workers=1, progress=False)
    row = results / f"row1_{table4.ERROR_SETS[-1]}"
    for damage in _spoiled(row):
        before = _tree(tmp_path)
        r = _cli("report", "--results", str(results), "--reports", str(tmp_path / "reports"),
                 "--quiet")
        lines = r.stderr.strip().splitlines()
        assert r.returncode == 2 and len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
        assert f"{row}: the batch files hold 2 of {RUNS} runs" in lines[0], lines[0]
        assert f"`insbench run {row / 'scenario.yaml'} --out {row}`" in lines[0], lines[0]
        assert _tree(tmp_path) == before, damage


def test_report_without_results_leaves_a_committed_table4_untouched(tmp_path, capsys):
    """``insbench report`` in a clone with no results: by default it writes to
    results/table4/reports, and told ``--reports`` a folder holding the committed 100-run
    Table 4, it refuses in one line (exit 2) and every file there keeps its bytes; so does
    ``insbench table4 --runs 0`` there.  ``--force`` replaces it."""
    import shutil
    from pathlib import Path
    from insbench import cli
    root = Path(__file__).resolve().parents[2]
    committed = tmp_path / "reports"
    shutil.copytree(root / "reports", committed)
    before = {p.name: p.read_bytes() for p in committed.iterdir() if p.is_file()}
    for argv in (["report", "--results", str(tmp_path / "none"), "--reports", str(committed)],
                 ["table4", "--runs", "0", "--results", str(tmp_path / "t4"), "--reports", str(committed),
                  "--quiet"]):
        try:
            code = cli.main(argv)
        except SystemExit as e:  # (argparse exits through SystemExit)
            code = e.code
        err = capsys.readouterr().err.strip().splitlines()
        assert code == 2 and len(err) == 1 and "--force" in err[0] and "100 runs" in err[0], (argv, err)
    assert {p.name: p.read_bytes() for p in committed.iterdir() if p.is_file()} == before
    from insbench.studies import table4
    assert table4.REPORTS == "results/table4/reports"


def _spoiled(out):
    """The results folder ``out`` with its last batch file cut in half ("damaged"), then
    removed ("missing"): yields the damage after doing it; puts the file back at the end."""
    last = sorted((out / "runs").glob("batch_*.npz"))[-1]
    whole = last.read_bytes()
    last.write_bytes(whole[:len(whole) // 2])
    yield "damaged"
    last.unlink()
    yield "missing"
    last.write_bytes(whole)


def _tree(folder):
    """{relative path: bytes} of every file below ``folder``."""
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def test_export_reads_whole_results_only_and_writes_nothing_else(tmp_path):
    """``insbench export`` of a folder missing a batch, and of one whose batch file is damaged:
    exit 2, one line saying how many runs are there and how to complete them, and not a byte
    written (the folder compared before and after); ``--out`` a folder, or in a folder that
    does not exist: the same, naming ``--out``; on the whole results it writes the file."""
    sc, path = _tiny(tmp_path)
    out = tmp_path / "out"
    assert _cli("run", str(path), "--out", str(out), "--quiet", "--workers", "1",
                "--no-recording").returncode == 0
    assert _cli("export", str(out), "--out", str(tmp_path / "whole.parquet")).returncode == 0
    for damage in _spoiled(out):
        before = _tree(tmp_path)
        r = _cli("export", str(out))
        lines = r.stderr.strip().splitlines()
        assert r.returncode == 2 and len(lines) == 1 and "Traceback" not in r.stderr, (damage, r.stderr)
        assert f"2 of {RUNS} runs" in lines[0] and "insbench run" in lines[0], lines[0]
        assert _tree(tmp_path) == before, damage
    for dest, says in ((tmp_path, "is a folder"), (tmp_path / "nowhere" / "s.parquet", "no folder")):
        before = _tree(tmp_path)
        r = _cli("export", str(out), "--out", str(dest))
        lines = r.stderr.strip().splitlines()
        assert r.returncode == 2 and len(lines) == 1 and "--out" in lines[0] and says in lines[0], r.stderr
        assert _tree(tmp_path) == before
