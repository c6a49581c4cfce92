"""A driven filter is untrusted code (``runs.filter_contract``): every breach of its contract,
an exception or a hang, is one line that names the filter, the run, the verb and the epoch;
``run``, ``check`` and ``compare`` exit with the filter's own status (5) and keep the finished
runs; ``check --json`` prints an ``"error"``, never a ``"pass"``.

The filters: ``tests/user_filters/misbehaving.py``, the minimal filter with one fault each;
the faults that need an epoch appear at the 100th interval of the fine alignment
(``FAULT_T`` = 400 s from t = 0; its first update is at 301 s)."""

import json
import os
import sys
import time

import numpy as np
import pytest
import yaml

from insbench.errors import FilterFailure
from insbench.estimation import alignment, filters
from insbench.runs import filter_contract
from insbench.sensors import aids
from insbench.sensors.imu_errors import ImuSpec

from conftest import ROOT, aided_runs, cli_in_process, cli_process

sys.path.insert(0, str(ROOT / "tests/user_filters"))
import misbehaving  # noqa: E402  (found as the bench finds it: from the working directory)

SPEC = ImuSpec.from_field_units(gyro_bias_dph=0.0011, arw_dpsh=0.0011, accel_bias_ug=30)
CONFIG = alignment.AlignmentConfig(duration=600.0, coarse=300.0)
GNSS = aids.GnssSpec(rate_hz=0.2, sigma_white=(3.0, 3.0, 3.0))
FILTERS = ROOT / "tests/user_filters"
EXIT_FILTER = 5  # insbench.errors.FilterFailure's exit status, as the README documents it


def _broke(cls, **kw):
    """The FilterBroke that running ``cls`` (2 runs, the GNSS-aided study at rest) raises."""
    with pytest.raises(filter_contract.FilterBroke) as e:
        aided_runs(SPEC, GNSS, 0.05, 2, 5.0, 5.0, seed=1, config=CONFIG, factory=cls, **kw)
    return e.value


#: each fault, the verb and epoch the line must name, and what it must say was expected
BREACHES = [
    ("RaisesInInit", "construction", "raised RuntimeError: cannot start"),
    ("Abstract", "construction", "raised TypeError: Can't instantiate abstract class"),
    ("NoLayout", "construction", "must set self.layout = layout"),
    ("PSmaller", "construction", "P has shape (11, 11), expected (12, 12)"),
    ("RaisesInUpdate", "update at t = 400.000 s", "raised ValueError: singular matrix in my gain"),
    ("InnovationOneLonger", "update at t = 301.000 s",
     "returned an innovation of shape (3,), expected (2,) (the measurement's rows)"),
    ("ReturnsNone", "update at t = 301.000 s", "returned None; it must return the innovation"),
    ("InnovationOfStrings", "update at t = 301.000 s", "the innovation holds no numbers (<U2)"),
    ("InnovationRagged", "update at t = 301.000 s",
     "returned an innovation of shape (not an array), expected (2,)"),
    ("FeedbackOneShorter", "feedback at t = 301.000 s", "returned shape (11,), expected (12,)"),
    ("NaNFromEpoch", "update at t = 400.000 s", "x is not finite in state 5 (dv_D)"),
    ("NegativeVariance", "predict at t = 400.000 s", "P has a negative variance, P[3, 3] = -"),
    # symmetry and definiteness are tested in full where P is used (each record, the end of
    # the alignment: 600 s)
    ("Asymmetric", "feedback at t = 600.000 s", "P is not symmetric: P[3, 4] and P[4, 3] (dv_N, dv_E)"),
    ("NotPositive", "feedback at t = 600.000 s", "P is not positive semi-definite"),
    ("Exits", "update at t = 400.000 s", "raised SystemExit"),
]


@pytest.mark.parametrize("name, where, says", BREACHES, ids=[b[0] for b in BREACHES])
def test_each_breach_is_one_line_that_names_the_filter_run_verb_and_epoch(name, where, says):
    e = _broke(getattr(misbehaving, name))
    text = str(e)
    assert "\n" not in text
    assert text.startswith(f"filter {name}, run 0, {where}: "), text
    assert says in text, text
    assert isinstance(e, FilterFailure) and e.exit_status == EXIT_FILTER
    raised = "raised" in says
    assert bool(e.detail) == raised  # the filter's traceback where it raised, for the file
    if raised:
        assert "Traceback" in e.detail and "Traceback" not in text and 'File "' not in text


def test_a_correct_filter_passes_the_contract_and_its_numbers_do_not_change():
    """The minimal filter through the contract: the same errors as the compiled
    truth-linearised ES-KF (its arithmetic) to 1e-6 m (as without it, test_navigation_filters)
    -- the checks read, never alter."""
    from minimal_filter import MinimalKF
    a = aided_runs(SPEC, GNSS, 0.05, 2, 5.0, 5.0, seed=1, config=CONFIG, factory=MinimalKF)
    b = aided_runs(SPEC, GNSS, 0.05, 2, 5.0, 5.0, seed=1, config=CONFIG,
                   factory=filters.TruthLinearisedKF)
    np.testing.assert_allclose(a.errors()["radial"], b.errors()["radial"], rtol=0, atol=1e-6)


def test_a_filter_that_loops_is_stopped_off_the_main_thread_at_its_limit():
    """Runs threaded (2 threads): the watchdog stops a filter looping in Python within its
    limit plus the watchdog's period and the time to reach the fault (a few seconds)."""
    t0 = time.monotonic()
    e = _broke(misbehaving.LoopsForever, contract=filter_contract.Contract("loops", 1.0), workers=2)
    assert "took longer than 1 s (filter.time_limit_s)" in str(e)
    assert "while self.late" in e.detail  # where it was when it was stopped
    assert time.monotonic() - t0 < 1.0 + 10.0


def _study(tmp_path, filter_type, runs=4, limit=None, name="study.yaml"):
    """The CI consistency study shortened (6 min, 5 Hz, batches of 2) with ``filter_type``."""
    d = yaml.safe_load((ROOT / "scenarios/aided/check_gnss_outage.yaml").read_text())
    d["navigation"]["duration_h"] = 0.1
    d["aiding"]["gnss"]["outages"] = {"windows_h": [[0.02, 0.04]]}
    d["imu"]["rate_hz"] = 5
    d["analysis"].update(runs=runs, batch_runs=2)
    d["filter"] = {"type": filter_type} | ({} if limit is None else {"time_limit_s": limit})
    path = tmp_path / name
    path.write_text(yaml.safe_dump(d))
    return path


def test_a_hanging_filter_is_stopped_at_its_limit_and_the_finished_runs_are_kept(tmp_path, monkeypatch):
    """Local worker processes: the filter is complete on 4 runs; the same scenario raised to
    8 runs, its filter now hanging (a sleep, interrupted by the worker's interval timer),
    ``insbench run`` as a process: exit 5, one line on stderr that says 4 of 8 runs are kept
    and how to resume, its traceback beside the results; stopped within the limit plus
    10 s of the moment the first of its filters fell asleep; the 4 batch files untouched, and
    the resume completes the 8."""
    path, out = _study(tmp_path, "misbehaving:SleepsWhenTold", runs=4, limit=2), tmp_path / "out"
    cwd = FILTERS
    monkeypatch.chdir(cwd)
    monkeypatch.setenv(misbehaving.SLEEP_ENV, "0")  # (the worker processes inherit it)
    r = cli_in_process("run", path, "--out", out, "--quiet", "--workers", "2", "--no-recording")
    assert r.returncode == 0, r.stderr
    before = {p.name: p.read_bytes() for p in (out / "runs").iterdir()}
    d = yaml.safe_load(path.read_text())
    d["analysis"]["runs"] = 8
    path.write_text(yaml.safe_dump(d))
    stamps = tmp_path / "sleeps"
    r = cli_process("run", path, "--out", out, "--quiet", "--workers", "2", "--no-recording",
                    cwd=cwd, env={misbehaving.SLEEP_ENV: "1", misbehaving.STAMP_ENV: str(stamps)})
    ended = time.time()
    lines = r.stderr.strip().splitlines()
    assert r.returncode == EXIT_FILTER and len(lines) == 1, r.stderr
    assert lines[0].startswith("insbench run: filter failed: filter misbehaving:SleepsWhenTold, run ")
    assert "update at t = 400.000 s: took longer than 2 s (filter.time_limit_s)" in lines[0]
    assert f"4 of 8 runs are kept in {out}" in lines[0] and "run the same command again" in lines[0]
    assert "time.sleep(1e6)" in (out / "filter-error.txt").read_text()
    assert {p.name: p.read_bytes() for p in (out / "runs").iterdir()} == before
    # the command ended within the limit plus 10 s of the first filter that fell asleep
    first = min(float(t) for t in stamps.read_text().split())
    assert ended - first < 2.0 + 10.0, ended - first
    r = cli_in_process("run", path, "--out", out, "--quiet", "--workers", "2", "--no-recording",
                       "--json")
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout.strip().splitlines()[-1])["runs"] == 8


def test_check_tells_a_crash_from_a_verdict(tmp_path, monkeypatch):
    """``insbench check`` on a filter that raises: exit 5 (not 1, a verdict), one line on
    stderr, with ``--json`` one JSON line with "error" and no "pass"; the traceback saved."""
    monkeypatch.chdir(FILTERS)
    path = _study(tmp_path, "eskf")
    r = cli_in_process("check", path, "--filter", "misbehaving:RaisesInUpdate", "--runs", "10", "--low-power",
                       "--out", tmp_path / "c", "--quiet", "--json", "--workers", "1")
    assert r.returncode == EXIT_FILTER, r.stderr
    err = r.stderr.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("insbench check: filter failed: filter "
                                               "misbehaving:RaisesInUpdate, run 0, update"), err
    doc = json.loads(r.stdout.strip().splitlines()[-1])
    assert "pass" not in doc and doc["exit_status"] == EXIT_FILTER
    assert "singular matrix in my gain" in doc["error"]
    traceback_file = doc["error"].split("its traceback is in ")[1].split(";")[0]
    assert "raise ValueError" in open(traceback_file).read()


def test_compare_names_the_filter_that_broke(tmp_path, monkeypatch):
    monkeypatch.chdir(FILTERS)
    path = _study(tmp_path, "eskf", runs=2)
    r = cli_in_process("compare", path, "--filters", "minimal_filter:MinimalKF,misbehaving:ReturnsNone",
                       "--out", tmp_path / "cmp", "--quiet", "--workers", "1")
    err = r.stderr.strip().splitlines()
    assert r.returncode == EXIT_FILTER and len(err) == 1, r.stderr
    assert "filter misbehaving:ReturnsNone, run 0, update at t = 301.000 s: returned None" in err[0]


def test_an_abstract_filter_is_refused_by_validate(tmp_path, monkeypatch):
    monkeypatch.chdir(FILTERS)
    r = cli_in_process("validate", _study(tmp_path, "misbehaving:Abstract"))
    err = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(err) == 1, r.stderr
    assert "Abstract does not implement P, feedback, x" in err[0], err


def test_the_time_limit_is_not_part_of_the_scenarios_identity(tmp_path):
    from insbench import scenario
    a = scenario.load(_study(tmp_path, "eskf"))
    b = scenario.load(_study(tmp_path, "eskf", limit=60, name="limit.yaml"))
    assert a.sha256() == b.sha256() and a.run_identity() == b.run_identity()
    assert b.filter_time_limit_s == 60.0 and a.filter_time_limit_s == filter_contract.DEFAULT_TIME_LIMIT_S
    assert os.environ.get(misbehaving.SLEEP_ENV) in (None, "0")  # nothing leaked here


@pytest.mark.parametrize("body, says", [
    ("import sys\nsys.exit(0)\n", "(SystemExit: 0)"),
    ("import argparse\np = argparse.ArgumentParser()\np.add_argument('x')\np.parse_args()\n",
     "(SystemExit: 2; it wrote: "),
])
def test_a_filter_file_that_exits_or_parses_argv_at_import_is_one_line(tmp_path, monkeypatch, body, says):
    """A filter file that calls sys.exit, or parses its command line, at import: ``validate``
    (and so ``run``) exit 2 with one line naming the file (it had ended the command with
    exit 0, or printed its own usage line); it is imported with sys.argv = [its path]."""
    (tmp_path / "exits.py").write_text(body)
    monkeypatch.chdir(tmp_path)
    r = cli_in_process("validate", _study(tmp_path, "exits.py:F"))
    err = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(err) == 1, r.stderr
    assert "filter.type: 'exits.py:F': cannot import 'exits.py'" in err[0] and says in err[0], err


def test_two_filters_of_one_class_name_from_two_files_get_two_folders(tmp_path):
    """``compare``'s folders: a class name shared by two files is told apart by the file's
    stem (it was one folder: the second filter resumed the first's runs as its own); one
    filter named twice is refused, one line, nothing written."""
    from insbench.studies import compare
    r = cli_in_process("compare", _study(tmp_path, "eskf"), "--filters", "eskf,ekf,eskf",
                       "--out", tmp_path / "cmp", "--quiet")
    assert r.returncode == 2 and r.stderr.strip() == ("insbench compare: error: --filters: eskf "
                                                      "given twice (each filter once)"), r.stderr
    assert not (tmp_path / "cmp").exists()
    names = ["eskf", "a/kf.py:KF", "b/other.py:KF", "pkg.mod:KF", "ukf.py:NavigationUKF"]
    dirs = compare.labels(names)
    assert dirs == {"eskf": "eskf", "a/kf.py:KF": "kf_KF", "b/other.py:KF": "other_KF",
                    "pkg.mod:KF": "mod_KF", "ukf.py:NavigationUKF": "NavigationUKF"}
    assert len(set(compare.labels(["a/kf.py:KF", "b/kf.py:KF"]).values())) == 2
