"""Hardening: bad input through the real command line, interrupted runs, determinism, health."""

import os
from pathlib import Path
import signal
import subprocess
import time

import numpy as np
import pandas as pd
import pytest

from insbench import scenario
from insbench.estimation import alignment, covariance
from insbench.runs import montecarlo, run, worker
from insbench.sensors import imu_errors
from insbench.timing import Timing
from insbench.truth.motions import after_alignment
from insbench.truth.trajectory import Trajectory

from conftest import CLI, LAT, cli_in_process, cli_process, dask_processes, table4_motions, tiny_scenario

ROOT = Path(__file__).resolve().parents[2]
BAD = ROOT / "tests" / "bad_scenarios"


def _corpus():
    """[(file, fragment of the expected line, commands that must refuse it)]."""
    out = []
    for line in (BAD / "EXPECTED.tsv").read_text().splitlines():
        if line and not line.startswith("#"):
            name, fragment, *which = line.split("\t")
            out.append((BAD / name, fragment, which[0].split(",") if which else ["validate", "run"]))
    return out


def _cli(*args, cwd=None):
    """The command line in this process (``conftest.cli_in_process``): these tests judge its
    exit status, messages and files; where the process itself is the point (a signal, a
    killed worker) the run is started with ``CLI`` as a process."""
    return cli_in_process(*args, cwd=cwd)


def _generated_cases(d):
    """Cases that are files no repository should hold: a name with a newline in it, a file
    over the size limit, a base that is a symlink loop."""
    from insbench.scenario.yaml_reader import MAX_BYTES
    d.mkdir()
    odd = d / "bad\nname.yaml"
    odd.write_text("name: bad\nsite: {lat_deg: 95}\nerrors: {preset: paper_section4}\n")
    big = d / "big.yaml"
    big.write_text("# padding\n" * (MAX_BYTES // 10 + 1))
    (d / "loop_a.yaml").symlink_to("loop_b.yaml")  # a symlink loop, which no checkout should hold
    (d / "loop_b.yaml").symlink_to("loop_a.yaml")
    loop = d / "extends_a_symlink_loop.yaml"
    loop.write_text("extends: loop_a.yaml\nname: bad\n")
    return [(odd, "site.lat_deg: Input should be less than or equal to 89", ["validate", "run"]),
            (big, "larger than 1024 KiB", ["validate", "run"]),
            (loop, "extends: loop_a.yaml: cannot resolve the path (a symlink loop)", ["validate", "run"])]


def test_corpus_has_at_least_80_cases():
    assert len(_corpus()) >= 80


SECONDS_PER_CASE = 5.0  # per command and case, the alias bomb included


def _refusal_problems(path, fragment, which, cwd, cli):
    """What is wrong with how ``cli`` (``cli_in_process`` or ``cli_process``) refuses the bad
    scenario ``path`` under each command of ``which``, run in the empty folder ``cwd``: not
    exactly one line naming the file (control characters escaped) and the problem, not exit
    status 2, a traceback, over the time limit, or anything written."""
    commands = {"validate": ["validate", str(path)], "run": ["run", str(path), "--quiet"]}
    shown = "".join(c if c.isprintable() else repr(c)[1:-1] for c in str(path))
    problems = []
    for cmd in which:
        t0 = time.time()
        r = cli(*commands[cmd], cwd=cwd)
        took = time.time() - t0
        lines = r.stderr.strip().splitlines()
        if (r.returncode != 2 or len(lines) != 1 or "Traceback" in r.stderr
                or fragment not in lines[0] or shown not in lines[0]):
            problems.append(f"{path.name} {cmd}: rc {r.returncode}, stderr {r.stderr[:500]!r}")
        if took > SECONDS_PER_CASE:
            problems.append(f"{path.name} {cmd}: took {took:.1f} s")
    if any(cwd.iterdir()):
        problems.append(f"{path.name}: wrote {[p.name for p in cwd.iterdir()]}")
    return problems


def test_bad_scenarios_through_the_command_line(tmp_path):
    """Each file: exactly one line naming the file (control characters escaped) and the
    problem, exit status 2, no traceback, within the time limit, and nothing written: the
    working directory (a fresh one per case, holding the default results/) is left empty.
    The command line in this process (its parser and messages are the point; the exit
    status is main's, which the entry point exits with); the process boundary is the next
    test's."""
    cases = _corpus() + _generated_cases(tmp_path / "generated")
    problems = []
    for i, (path, fragment, which) in enumerate(cases):
        cwd = tmp_path / f"cwd_{i}"  # the default output directory, results/<name>, is in it
        cwd.mkdir()
        problems += _refusal_problems(path, fragment, which, cwd, cli_in_process)
    assert not problems, "\n".join(problems)


def test_bad_scenarios_through_the_process(tmp_path):
    """The same through ``python -m insbench.cli`` as its own process, for a case of each
    kind of refusal (the YAML reader's, the schema's bounds, a check made before any work --
    the scheduler, which ``validate`` makes too --, a name with a newline in it): the exit status, the one line and no traceback survive
    the interpreter."""
    cases = _corpus()
    sample = [cases[0], next(c for c in cases if "Input should be" in c[1]),
              next(c for c in cases if "no dask scheduler" in c[1]), _generated_cases(tmp_path / "generated")[0]]
    problems = []
    for i, (path, fragment, which) in enumerate(sample):
        cwd = tmp_path / f"cwd_{i}"
        cwd.mkdir()
        problems += _refusal_problems(path, fragment, which, cwd, cli_process)
    assert len(sample) == 4 and not problems, "\n".join(problems)


def test_output_directories_that_cannot_be_made(tmp_path):
    """--out through a regular file, and under a root where nothing can be created: one line,
    exit 2, nothing written, before any work."""
    sc, path = _tiny(tmp_path, runs=1, nav_h=0.5, rate=10.0)
    a_file = tmp_path / "a_file"
    a_file.write_text("")
    for out, fragment in ((a_file / "out", "is not a directory"), (a_file, "exists and is not a directory"),
                          ("/proc/insbench/out", "cannot")):
        r = _cli("run", str(path), "--out", str(out), "--quiet")
        lines = r.stderr.strip().splitlines()
        assert r.returncode == 2 and len(lines) == 1 and fragment in lines[0], r.stderr
        assert "Traceback" not in r.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a_file", "tiny.yaml"]


def test_a_worker_count_below_one_is_one_line_and_exit_2(tmp_path):
    """--workers -3 and --workers 0 (which meant all cores, silently): refused in one line
    naming the option, exit 2, nothing written."""
    sc, path = _tiny(tmp_path, runs=1, nav_h=0.5, rate=10.0)
    for n in ("-3", "0"):
        r = _cli("run", str(path), "--workers", n, "--out", str(tmp_path / "out"), "--quiet")
        lines = r.stderr.strip().splitlines()
        assert r.returncode == 2 and len(lines) == 1 and "--workers" in lines[0], r.stderr
    assert not (tmp_path / "out").exists()


def test_run_says_why_a_number_is_missing_and_takes_a_seed(tmp_path):
    """``insbench run --runs 2 --seed 5``: the seed is the study's (its scenario.yaml says so,
    and the runs differ from the scenario's own seed), the index row says why it is empty,
    and no standard error is printed for 2 runs; --seed -1 and ``view`` on a file that is
    not a recording are one line and exit 2."""
    import yaml
    sc, path = _tiny(tmp_path, runs=2, nav_h=0.5, rate=10.0)
    outs = {}
    for seed in (None, 5):
        out = tmp_path / f"seed_{seed}"
        r = _cli("run", str(path), "--out", str(out), "--quiet", "--no-recording",
                 *(() if seed is None else ("--seed", str(seed))))
        assert r.returncode == 0, r.stderr
        outs[seed] = pd.read_parquet(out / "runs.parquet")
    assert yaml.safe_load((out / "scenario.yaml").read_text())["analysis"]["seed"] == 5
    assert not outs[None]["trms_m"].equals(outs[5]["trms_m"])
    assert "no standard error below 10 runs" in r.stdout and "s.e." not in r.stdout
    assert "index eq48+eq58  - (applies to a stationary ship" in r.stdout, r.stdout
    not_rrd = tmp_path / "x.rrd"
    not_rrd.write_text("not a recording")
    for args, field in ((("run", str(path), "--seed", "-1"), "--seed"),
                        (("view", str(not_rrd)), "not a Rerun recording")):
        r = _cli(*args)
        lines = r.stderr.strip().splitlines()
        assert r.returncode == 2 and len(lines) == 1 and field in lines[0], r.stderr


def test_example_scenarios_validate_within_the_bounds():
    """The bounds refuse nothing that the bench ships (and change no identity)."""
    files = sorted((ROOT / "scenarios").glob("*/*.yaml"))
    r = _cli("validate", *map(str, files))
    assert r.returncode == 0, r.stderr
    assert len(r.stdout.splitlines()) == len(files)


# ------------------------------------------------------------------ interrupted runs

def _tiny(tmp_path, runs=6, nav_h=12.0, rate=25.0, batch=1):
    """The interrupted study (and the short ones the other tests ask for): 6 runs of 12 h at
    25 Hz, one per batch file, sized so that a run is still going when it is interrupted:
    the five runs after the first batch file take about 2 s on one core (0.4 s each), the
    test sees the file and signals within 0.05 s."""
    return tiny_scenario(tmp_path, runs, nav_h, rate, batch)


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    d = tmp_path_factory.mktemp("ref")
    sc, path = _tiny(d)
    montecarlo.simulate(sc, d / "out", workers=1, progress=False)
    return sc, pd.read_parquet(d / "out" / "runs.parquet"), pd.read_parquet(d / "out" / "envelopes.parquet")


def _wait_for_batches(out, n, proc, timeout=120):
    t0 = time.time()
    while time.time() - t0 < timeout:
        if len(list((out / "runs").glob("batch_*.npz"))) >= n:
            return
        if proc.poll() is not None:
            raise AssertionError(f"finished before the interrupt: {proc.stderr.read()}")
        time.sleep(0.05)
    raise AssertionError("no batch appeared")


def _start_after_first_batch(path, out, *extra, timeout=120):
    """Start ``insbench run`` in the background; return once its first batch is on disk."""
    # as a terminal's foreground job has it: SIGINT at its default, even when this suite
    # runs as a background job (which starts with SIGINT ignored, and Python then keeps it so)
    proc = subprocess.Popen(CLI + ["run", str(path), "--out", str(out), "--quiet", *extra],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "PYTHONPATH": str(ROOT)},
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    _wait_for_batches(out, 1, proc, timeout)
    return proc


def _same_as_reference(out, reference):
    _, runs, env = reference
    pd.testing.assert_frame_equal(pd.read_parquet(out / "runs.parquet"), runs, check_exact=True)
    pd.testing.assert_frame_equal(pd.read_parquet(out / "envelopes.parquet"), env, check_exact=True)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_interrupted_run_resumes_bit_for_bit(sig, tmp_path, reference):
    sc, path = _tiny(tmp_path)
    out = tmp_path / "out"
    proc = _start_after_first_batch(path, out, "--workers", "1")
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert "runs are kept" in err and "resume" in err
    kept = len(list((out / "runs").glob("batch_*.npz")))
    assert 1 <= kept < sc.analysis.runs
    assert not list(out.glob("*.parquet"))  # no half-written results that look whole
    r = _cli("run", str(path), "--out", str(out), "--workers", "1", "--quiet")
    assert r.returncode == 0, r.stderr
    _same_as_reference(out, reference)


def test_killed_worker_process_loses_no_finished_run(tmp_path, reference):
    import psutil
    sc, path = _tiny(tmp_path)
    out = tmp_path / "out"
    proc = _start_after_first_batch(path, out, "--workers", "2")
    workers = [c for c in psutil.Process(proc.pid).children(recursive=True)
               if "multiprocessing" in " ".join(c.cmdline()) and "resource_tracker" not in
               " ".join(c.cmdline())]
    assert workers
    workers[0].send_signal(signal.SIGKILL)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130 and "worker process died" in err, err
    r = _cli("run", str(path), "--out", str(out), "--workers", "2", "--quiet")
    assert r.returncode == 0, r.stderr
    _same_as_reference(out, reference)


def test_dask_scheduler_that_goes_away(tmp_path, reference):
    """An external scheduler stopped mid-batch: a clear message, finished runs kept, resume."""
    sc, path = _tiny(tmp_path)
    out = tmp_path / "out"
    address, sched, worker = dask_processes(ROOT)
    try:
        proc = _start_after_first_batch(path, out, "--scheduler", address, timeout=180)
        sched.kill()
        _, err = proc.communicate(timeout=120)
    finally:
        for p in (sched, worker):
            p.kill()
            p.wait()
    assert proc.returncode == 130 and "dask" in err and "Traceback" not in err, err
    assert list((out / "runs").glob("batch_*.npz"))
    r = _cli("run", str(path), "--out", str(out), "--workers", "2", "--quiet")
    assert r.returncode == 0, r.stderr
    _same_as_reference(out, reference)


def test_output_directory_of_another_scenario_is_refused_by_the_cli(tmp_path):
    sc, path = _tiny(tmp_path, runs=1, nav_h=0.5, rate=10.0)
    out = tmp_path / "out"
    assert _cli("run", str(path), "--out", str(out), "--quiet", "--workers", "1").returncode == 0
    other = tmp_path / "other.yaml"
    other.write_text(path.read_text().replace("seed: 2026", "seed: 5"))
    r = _cli("run", str(other), "--out", str(out), "--quiet", "--workers", "1")
    assert r.returncode == 2 and "another scenario" in r.stderr and len(r.stderr.splitlines()) == 1
    assert _cli("run", str(other), "--out", str(out), "--quiet", "--workers", "1",
                "--force").returncode == 0


# ------------------------------------------------------------------ determinism, health

def test_numbers_do_not_depend_on_the_chunk_size(tmp_path):
    sc, _ = _tiny(tmp_path, runs=2, nav_h=2.0, rate=20.0)
    text = sc.canonical_json()
    a = worker.run_batch(text, [0, 1], chunk_s=600.0)
    b = worker.run_batch(text, [0, 1], chunk_s=77.0)
    for k in a:
        assert np.array_equal(a[k], b[k]), k


def test_non_finite_state_stops_the_run_with_time_and_run():
    config = alignment.AlignmentConfig(duration=600.0)
    traj = Trajectory(after_alignment(table4_motions(LAT)["stationary"], config.duration))
    spec = imu_errors.ImuSpec.from_field_units(gyro_bias_dph=0.001)
    errors = imu_errors.ImuErrors.fixed(2, b_g=[[0.0, 0.0, 0.0], [0.0, np.nan, 0.0]])
    rngs = [np.random.default_rng(i) for i in range(4)]
    with pytest.raises(covariance.NumericalHealthError, match=r"run 8: non-finite alignment state at t = 600"):
        run.align_and_navigate(traj, spec, errors, rngs[:2], rngs[2:], config,
                                 Timing.for_alignment(config, 0.1, 1.0, 600.0), run_ids=[7, 8])


def test_poles_are_refused_at_validation():
    text = (ROOT / "scenarios/examples/fog_grade_72h.yaml").read_text().replace(
        "lat_deg: 36.0", "lat_deg: 89.9")
    with pytest.raises(scenario.ScenarioError, match="site.lat_deg.*89"):
        scenario.loads(text, "x.yaml")


def test_every_option_says_what_it_is():
    """Each sub-command's every argument has a help text (units and defaults are written in
    it where they apply)."""
    import argparse
    from insbench import cli
    p = cli.parser()
    subs = next(a for a in p._actions if isinstance(a, argparse._SubParsersAction))
    missing = [f"{name} {a.dest}" for name, sp in subs.choices.items() for a in sp._actions
               if not isinstance(a, argparse._HelpAction) and not a.help]
    assert not missing, missing


def test_validate_imports_the_filter_and_the_workers_are_bounded(tmp_path):
    """``validate`` imports the scenario's filter as ``run`` does before any work: a filter
    file that does not parse is one line naming the file's field, exit 2, nothing written;
    ``--workers`` above ``fields.MAX_WORKERS`` is refused by the parser (it was accepted)."""
    from insbench.scenario.fields import MAX_WORKERS
    (tmp_path / "broken.py").write_text("def (:\n")
    sc = tmp_path / "sc.yaml"
    sc.write_text(f"extends: {ROOT}/scenarios/aided/check_gnss_outage.yaml\nname: ok\n"
                  f"filter: {{type: 'broken.py:Filt'}}\n")
    r = _cli("validate", str(sc), cwd=tmp_path)
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1 and "Traceback" not in r.stderr
    assert f"{sc}: filter.type: 'broken.py:Filt': cannot import 'broken.py' (SyntaxError" in lines[0]
    for workers in (str(MAX_WORKERS + 1), "5000"):
        r = _cli("run", str(ROOT / "scenarios/aided/check_gnss_outage.yaml"), "--workers", workers,
                 cwd=tmp_path)
        assert r.returncode == 2 and f"1..{MAX_WORKERS}" in r.stderr, r.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["broken.py", "sc.yaml"]


def test_each_sub_command_names_the_option_it_refuses_before_any_work(tmp_path):
    """A bad value of each Monte-Carlo command's options (found by sweeping every option of
    every sub-command with -1, 0, abc, 1e400 and /proc/x): one line that names the option the
    user typed, with the sub-command, exit 2, no traceback, nothing written, before any work.
    They were: a traceback (``table4 --scheduler abc``, ``compare --runs 0``, ``budget --out
    /proc/x``), late and unnamed (``--out /proc/x`` of run, check, compare, table4), or named
    wrongly (``compare --filters`` said ``--filter``; parser errors said ``insbench``, not
    ``insbench spec``).  /proc/x: a folder no one can create, root included."""
    sc = _tiny(tmp_path, runs=4, nav_h=0.5, rate=10.0)[1]
    cases = [(["compare", sc, "--filters", "abc"], "insbench compare: error: --filters: 'abc'"),
             (["compare", sc, "--runs", "0"], "analysis.runs (or --runs): a comparison needs at least 1 run"),
             (["table4", "--scheduler", "abc", "--quiet"], "insbench table4: error: --scheduler: "),
             (["check", sc, "--scheduler", "abc"], "insbench check: error: --scheduler: "),
             (["compare", sc, "--scheduler", "abc"], "insbench compare: error: --scheduler: "),
             (["spec", sc, "--hours", "-1"], "insbench spec: error: argument --hours: "),
             (["check", sc, "--alpha", "abc"], "insbench check: error: argument --alpha: ")]
    for cmd, flag in (("run", "--out"), ("check", "--out"), ("compare", "--out"), ("scan", "--out"),
                      ("budget", "--out"), ("covariance", "--out"), ("table4", "--results")):
        args = [cmd] + ([] if cmd == "table4" else [sc]) + [flag, "/proc/x"]
        cases.append((args, f"insbench {cmd}: error: {flag}: /proc/x"))
    for argv, says in cases:
        r = _cli(*argv, cwd=tmp_path)
        lines = r.stderr.strip().splitlines()
        assert r.returncode == 2 and len(lines) == 1 and "Traceback" not in r.stderr, (argv, r.stderr)
        assert says in lines[0], (argv, lines[0])
        assert sorted(p.name for p in tmp_path.iterdir()) == ["tiny.yaml"], argv


def test_a_base_file_run_by_mistake_says_which_files_to_run(tmp_path, monkeypatch):
    """Running a base (``scenarios/table4/base/table4.yaml``) said "name: Field required";
    now one line, exit 2, that says it is a base and names a scenario that extends it (one
    with a name before another base).  A file without a name that nothing extends keeps the
    schema's message.  ``view`` with no display opened nothing and exited 0: now exit 2 and
    one line that says how to see the recording."""
    base = ROOT / "scenarios/table4/base/table4.yaml"
    r = _cli("validate", str(base), cwd=ROOT)
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1, r.stderr
    assert "a base that scenarios extend, not a scenario" in lines[0]
    assert "such as scenarios/table4/row1_stationary.yaml" in lines[0], lines[0]
    lone = tmp_path / "lone.yaml"
    lone.write_text("site: {lat_deg: 36.0}\nerrors: {preset: paper_section4}\n")
    r = _cli("validate", str(lone), cwd=tmp_path)
    assert r.returncode == 2 and "name: Field required" in r.stderr, r.stderr
    from insbench.cli import RRD_MAGIC
    rrd = tmp_path / "x.rrd"
    rrd.write_bytes(RRD_MAGIC + b"\0" * 16)
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    r = _cli("view", str(rrd), cwd=tmp_path)
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1 and "no display here" in lines[0], r.stderr
    assert f"rerun {rrd} --web-viewer --bind 127.0.0.1" in lines[0]
