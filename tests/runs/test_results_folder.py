"""Results that cannot be mixed, doubled or lost: one owner per folder, runs found whatever
the split, a study that grows, dead workers noticed, no orphans, no stale temporaries, and
summaries from the batch files in bounded memory."""

import os
from pathlib import Path
import shutil
import signal
import subprocess
import sys
import time

import numpy as np
import pandas as pd
import psutil

from insbench.runs import montecarlo, storage

from conftest import cli_in_process, dask_processes, tiny_scenario

ROOT = Path(__file__).resolve().parents[2]
CLI = [sys.executable, "-m", "insbench.cli"]
ENV = {**os.environ, "PYTHONPATH": str(ROOT)}


def _cli(*args, timeout=300):
    return subprocess.run(CLI + list(args), capture_output=True, text=True, timeout=timeout, env=ENV)


def _start(*args):
    return subprocess.Popen(CLI + list(args), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=ENV)


def _wait_for(cond, proc, timeout=120, what="the condition"):
    t0 = time.time()
    while time.time() - t0 < timeout:
        if cond():
            return
        if proc is not None and proc.poll() is not None:
            raise AssertionError(f"finished before {what}: {proc.stderr.read()}")
        time.sleep(0.05)
    raise AssertionError(f"timed out waiting for {what}")


def _batch_files(out):
    return {f.name: f.stat().st_mtime_ns for f in (out / "runs").glob("batch_*.npz")}


def _frames(out):
    return pd.read_parquet(out / "runs.parquet"), pd.read_parquet(out / "envelopes.parquet")


def _same(out, ref):
    for a, b in zip(_frames(out), _frames(ref)):
        pd.testing.assert_frame_equal(a, b, check_exact=True)


# ------------------------------------------------------------------ one owner at a time

def test_a_second_command_on_a_folder_in_use_is_refused_and_writes_nothing(tmp_path):
    """The first command a process of its own (it holds the folder's lock), the second ones
    in this process (what they answer is the point: refused at once, in one line naming the
    owner); the first still running after them (6 runs of 4 h at 100 Hz, one at a time: the
    five after the first batch file take seconds, the refusals a fraction of one), and its
    results those of a fresh study."""
    sc, path = tiny_scenario(tmp_path, runs=6, nav_h=4.0, rate=100.0, batch=1)
    other = tmp_path / "other.yaml"
    other.write_text(path.read_text().replace("seed: 2026", "seed: 5"))
    out = tmp_path / "out"
    first = _start("run", str(path), "--out", str(out), "--quiet", "--workers", "1")
    _wait_for(lambda: _batch_files(out), first, what="the first batch")
    before = {p: p.read_bytes() for p in out.iterdir() if p.is_file()}
    for second in (other, path):  # another scenario, and the same one twice at once
        r = cli_in_process("run", second, "--out", out, "--quiet", "--workers", "1")
        lines = r.stderr.strip().splitlines()
        assert r.returncode == 2 and len(lines) == 1, r.stderr
        assert f"in use by another insbench command (PID {first.pid}, started" in lines[0]
    assert first.poll() is None, "the first command ended before the second ones were refused"
    assert before == {p: p.read_bytes() for p in before}  # nothing of the first was touched
    _, err = first.communicate(timeout=300)
    assert first.returncode == 0, err
    ref = tmp_path / "ref"
    montecarlo.simulate(sc, ref, workers=1, progress=False)
    _same(out, ref)
    assert storage.load_scenario(out).run_identity() == sc.run_identity()


def test_lock_is_released_by_the_kernel_when_the_owner_dies(tmp_path):
    sc, path = tiny_scenario(tmp_path, runs=6, nav_h=12.0, rate=100.0, batch=1)
    out = tmp_path / "out"
    p = _start("run", str(path), "--out", str(out), "--quiet", "--workers", "1")
    _wait_for(lambda: _batch_files(out), p, what="the first batch")
    p.send_signal(signal.SIGKILL)
    p.wait()
    with storage.FolderLock(out):  # free again
        pass


def test_stale_temporaries_are_removed_by_the_next_owner(tmp_path):
    sc, path = tiny_scenario(tmp_path, runs=2, nav_h=0.5, rate=10.0, batch=1)
    out = tmp_path / "out"
    assert cli_in_process("run", path, "--out", out, "--quiet", "--workers", "1").returncode == 0
    stale = [out / ".recording.rrd.tmp99999", out / "runs" / ".batch_000000_000000.npz.tmp4242"]
    for f in stale:
        f.write_bytes(b"left by a killed writer")
    assert cli_in_process("run", path, "--out", out, "--quiet", "--workers", "1").returncode == 0
    assert not any(f.exists() for f in stale)
    assert (out / "recording.rrd").is_file()


def test_no_lock_file_is_left_behind(tmp_path):
    """The lock file is there while a command owns the folder and gone when it lets go
    (finished or refused): a command leaves no byte it did not mean to."""
    sc, path = tiny_scenario(tmp_path, runs=2, nav_h=0.5, rate=10.0, batch=1)
    out = tmp_path / "out"
    with storage.FolderLock(out):
        assert (out / ".lock").is_file()
        r = cli_in_process("run", path, "--out", out, "--quiet", "--workers", "1")
        assert r.returncode == 2 and "in use by another insbench command" in r.stderr
        assert (out / ".lock").is_file()  # the refused command took nothing away
    assert not (out / ".lock").exists()
    assert cli_in_process("run", path, "--out", out, "--quiet", "--workers", "1").returncode == 0
    assert not (out / ".lock").exists()
    with storage.FolderLock(out):  # and the folder can be taken again
        pass


def _limited(limit_bytes):
    """A ``preexec_fn`` that caps every file the command (and its workers: limits are
    inherited) writes at ``limit_bytes``, as a full disk would: the write fails (EFBIG)
    instead of the process being killed (SIGXFSZ ignored)."""
    import resource

    def limit():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit_bytes, limit_bytes))
    return limit


def test_a_full_disk_mid_run_is_one_line_that_keeps_the_runs_and_resumes(tmp_path):
    """4 runs are done (two batch files of 2 runs); the study grows to 12 on a "disk" that
    takes no file longer than those (the new 4-run batch files are longer): through the
    worker pool and the serial path, one line, exit 6 (``errors.WriteFailure``), saying that
    4 of 12 runs are kept and how to resume, no temporary left; then, with room again, the
    same command finishes and its results are those of a fresh 12-run study."""
    sc, path = tiny_scenario(tmp_path, runs=4, nav_h=0.5, rate=10.0, batch=None)
    out = tmp_path / "out"
    assert cli_in_process("run", path, "--out", out, "--quiet", "--workers", "2",
                          "--no-recording").returncode == 0
    kept = _batch_files(out)
    assert len(kept) == 2
    limit = max(f.stat().st_size for f in (out / "runs").glob("batch_*.npz")) + 16
    for workers in ("2", "1"):
        r = subprocess.run(CLI + ["run", str(path), "--out", str(out), "--runs", "12", "--quiet",
                                  "--workers", workers, "--no-recording"], capture_output=True,
                           text=True, timeout=300, env=ENV, preexec_fn=_limited(limit))
        lines = r.stderr.strip().splitlines()
        assert r.returncode == 6 and len(lines) == 1, r.stderr
        assert "cannot write" in lines[0] and "File too large" in lines[0]
        assert f"4 of 12 runs are kept in {out}; make room" in lines[0]
        assert "run the same command again to resume" in lines[0]
        assert _batch_files(out) == kept
        assert not list(out.glob(".*.tmp*")) + list((out / "runs").glob(".*.tmp*"))
        assert not (out / ".lock").exists()
    r = _cli("run", str(path), "--out", str(out), "--runs", "12", "--quiet", "--workers", "2",
             "--no-recording")
    assert r.returncode == 0, r.stderr
    assert {k: v for k, v in _batch_files(out).items() if k in kept} == kept
    fresh = tmp_path / "fresh"
    montecarlo.simulate(sc.with_analysis(runs=12), fresh, workers=1, batch_size=12, progress=False)
    _same(out, fresh)


# ------------------------------------------------------------------ runs keyed by run id

def test_another_split_recomputes_nothing_and_counts_each_run_once(tmp_path):
    sc, path = tiny_scenario(tmp_path, runs=6, nav_h=2.0, rate=10.0, batch=2)
    out = tmp_path / "out"
    montecarlo.simulate(sc, out, workers=2, batch_size=2, progress=False)
    files = _batch_files(out)
    assert len(files) == 3
    # rerun with one worker and another batch size: every run is found, none recomputed
    r = _cli("run", str(path), "--out", str(out), "--quiet", "--workers", "1", "--no-recording")
    assert r.returncode == 0, r.stderr
    assert _batch_files(out) == files
    # batch files of another split in the same folder (overlapping runs) are never counted twice
    other = tmp_path / "other"
    montecarlo.simulate(sc, other, workers=1, batch_size=3, progress=False)  # 0-2, 3-5
    for f in (other / "runs").glob("batch_*.npz"):
        shutil.copy(f, out / "runs" / f.name)
    assert len(_batch_files(out)) == 5
    res = montecarlo.simulate(sc, out, workers=1, progress=False)
    assert res.run_ids == list(range(6))
    _same(out, other)
    # and the report counts them once as well
    _, found = montecarlo.load_result(out)
    assert found.n == 6


def test_raising_runs_computes_only_the_new_ones_and_matches_a_fresh_study(tmp_path):
    sc32, _ = tiny_scenario(tmp_path, runs=32, nav_h=1.0, rate=10.0, batch=8)
    out = tmp_path / "grown"
    montecarlo.simulate(sc32, out, workers=2, progress=False)
    before = _batch_files(out)
    sc40 = sc32.with_analysis(runs=40, batch_runs=None).model_copy(
        update={"description": "eight more runs"})
    res = montecarlo.simulate(sc40, out, workers=2, progress=False)
    after = _batch_files(out)
    assert {k: after[k] for k in before} == before  # runs 0..31 untouched
    new = sorted(set(after) - set(before))
    assert new and all(int(n.split("_")[1]) >= 32 for n in new)
    fresh = tmp_path / "fresh"
    montecarlo.simulate(sc40, fresh, workers=1, batch_size=40, progress=False)
    _same(out, fresh)
    assert res.run_ids == list(range(40))
    # lowering it uses the first runs, computing nothing
    res20 = montecarlo.simulate(sc40.with_analysis(runs=20), out, workers=2, progress=False)
    assert res20.run_ids == list(range(20)) and _batch_files(out) == after


def test_summaries_do_not_depend_on_the_epoch_chunk(tmp_path, monkeypatch):
    """The envelopes, computed in epoch chunks from memory-mapped batch files, equal those of
    one chunk bit for bit (a chunk of 7 epochs here)."""
    sc, _ = tiny_scenario(tmp_path, runs=5, nav_h=2.0, rate=10.0, batch=2)
    out = tmp_path / "out"
    whole = montecarlo.simulate(sc, out, workers=1, progress=False)
    monkeypatch.setattr(storage, "CHUNK_BYTES", 8 * 5 * 7)
    _, chunked = montecarlo.load_result(out)
    pd.testing.assert_frame_equal(chunked.envelopes, whole.envelopes, check_exact=True)
    x = np.concatenate([storage.load_batch(f, sc.run_identity())["phi_D"]
                        for f in sorted((out / "runs").glob("batch_*.npz"))])
    np.testing.assert_array_equal(chunked.envelope("phi_D", "p50"), np.percentile(x, 50, axis=0))


# ------------------------------------------------------------------ dead workers, orphans

def test_dask_worker_killed_with_its_nanny_ends_the_run(tmp_path):
    sc, path = tiny_scenario(tmp_path, runs=6, nav_h=12.0, rate=100.0, batch=1)
    out = tmp_path / "out"
    address, sched, nanny = dask_processes(ROOT)
    try:
        proc = _start("run", str(path), "--out", str(out), "--quiet", "--scheduler", address)
        _wait_for(lambda: _batch_files(out), proc, timeout=180, what="the first batch")
        for p in psutil.Process(nanny.pid).children(recursive=True) + [psutil.Process(nanny.pid)]:
            p.send_signal(signal.SIGKILL)
        t0 = time.time()
        _, err = proc.communicate(timeout=30)
        took = time.time() - t0
    finally:
        for p in (sched, nanny):
            p.kill()
            p.wait()
    lines = err.strip().splitlines()
    assert proc.returncode == 130 and len(lines) == 1 and "no dask worker" in lines[0], err
    assert "runs are kept" in lines[0] and took < 30
    assert _batch_files(out)


def test_sigkill_of_the_main_process_leaves_no_child_alive(tmp_path):
    sc, path = tiny_scenario(tmp_path, runs=6, nav_h=12.0, rate=100.0, batch=1)
    out = tmp_path / "out"
    proc = _start("run", str(path), "--out", str(out), "--quiet", "--workers", "2")
    _wait_for(lambda: _batch_files(out), proc, what="the first batch")
    children = psutil.Process(proc.pid).children(recursive=True)
    assert len(children) >= 2  # the pool's workers (and the resource tracker)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    gone, alive = psutil.wait_procs(children, timeout=5)
    assert not alive, [p.cmdline()[:3] for p in alive]
