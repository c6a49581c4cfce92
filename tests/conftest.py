"""Shared helpers of the test suite: the paper's latitude, a shortened Table 4 scenario, insbench's
command line in this process (``cli_in_process``) and as a process (``cli_process``), a dask
scheduler and worker as processes, and the grouping of the tests that share an expensive
fixture onto one pytest-xdist worker (``pytest_collection_modifyitems``).

A test starts worker processes (``--workers 2``, or the default of one per core) only where
the pool is the point (the same numbers for 1 and 2 workers and dask, a killed worker, a
full disk met by a worker); a test of a study's verdict, tables or files runs it with
``--workers 1``, in its own process: the two xdist workers already fill the cores, and each
spawned worker would start an interpreter and load the compiled kernels again."""

from contextlib import redirect_stderr, redirect_stdout
from dataclasses import dataclass
import io
import json
import os
from pathlib import Path
import socket
import subprocess
import sys
import traceback

import pytest
import yaml

from insbench import scenario, units as u
from insbench.truth.motions import table4_motions  # noqa: F401  (used by the tests)

LAT = 36.0 * u.DEG  # the paper's latitude
ROOT = Path(__file__).resolve().parent.parent
CLI = [sys.executable, "-m", "insbench.cli"]


@dataclass
class Completed:
    """What a command left: its exit status and its standard output and error (as
    ``subprocess.CompletedProcess``)."""
    returncode: int
    stdout: str
    stderr: str


def cli_process(*args, cwd=None, timeout=300, env=None):
    """``insbench ARGS`` as its own process (``python -m insbench.cli``): for the tests whose
    point is the process boundary (exit statuses through the interpreter, signals, locks,
    killed workers); ``env``: variables added to this process's environment."""
    return subprocess.run([*CLI, *map(str, args)], capture_output=True, text=True,
                          timeout=timeout, cwd=cwd,
                          env={**os.environ, "PYTHONPATH": str(ROOT), **(env or {})})


def cli_in_process(*args, cwd=None):
    """``insbench ARGS`` in this process: ``cli.main`` with its standard output and error
    captured, in the working directory ``cwd``, for the tests of parsing and messages.  The
    exit status is what the process would exit with (``sys.exit(main())``: main's return or
    its SystemExit); an exception escaping main is what the interpreter would do with it, a
    traceback on stderr and status 1.  Not thread-safe (it changes the working directory)."""
    from insbench import cli
    out, err = io.StringIO(), io.StringIO()
    here = os.getcwd()
    try:
        if cwd is not None:
            os.chdir(cwd)
        with redirect_stdout(out), redirect_stderr(err):
            try:
                code = cli.main([str(a) for a in args])
            except SystemExit as e:
                code = e.code
            except Exception:  # noqa: BLE001  (as the interpreter: a traceback, status 1)
                traceback.print_exc()
                code = 1
    finally:
        os.chdir(here)
    if code is None:
        code = 0
    elif not isinstance(code, int):  # sys.exit("message"): printed, status 1
        err.write(f"{code}\n")
        code = 1
    return Completed(code, out.getvalue(), err.getvalue())


#: the warm-up's scenarios (``warm_compiled_kernels``): a few minutes of the shipped examples
#: that between them reach every compiled kernel (the trajectory with turns and a sea state,
#: the IMU, the strapdown, both alignments, the aided loop with each aid, the turntable, the
#: covariance propagation)
WARM = (
    "scenarios/table4/row3_turn90_every_2h.yaml",  # first: no aid (``warm_leaf_kernels``)
    "scenarios/aided/check_gnss_outage.yaml",
    "scenarios/aided/dvl_24h_lock_loss.yaml",
    "scenarios/aided/speed_log_24h_current.yaml",
    "scenarios/aided/filters_heading_10deg.yaml",
    "scenarios/rotation/row1_dual_16pos.yaml",
    "scenarios/examples/sea_state_10kn.yaml",
)


def warm_compiled_kernels():
    """Compile (or load from numba's cache) the kernels the suite calls, once, before the
    xdist workers start: each shipped example above shortened to a 10 min alignment and
    10 min of navigation at 10 Hz, one Monte-Carlo run and its covariance.  With a warm
    cache this takes a few seconds; on a fresh clone it is the compilation the two workers
    would otherwise each do at the same time."""
    from insbench.runs import worker
    from insbench.studies import study
    for name in WARM:
        sc = scenario.load(ROOT / name)
        align = sc.alignment.model_copy(update={"duration_h": 600 / 3600, "coarse_s": 300})
        sc = sc.model_copy(update={
            "imu": sc.imu.model_copy(update={"rate_hz": 10.0}), "alignment": align,
            "analysis": sc.analysis.model_copy(update={"runs": 1})}).with_navigation(600 / 3600)
        worker.run_batch(sc.canonical_json(), [0])
        study.covariance_trms(sc)


def warm_leaf_kernels():
    """Compile (or load) the compiled verbs the warm-up's first study reaches only after its
    truth (the trajectory kernels, 15 s of compilation on a cold cache), on synthetic inputs
    of exactly the types the engine passes (C-contiguous float64 arrays, int64 and float64
    scalars, a Generator): first the navigator's loops (``_warm_navigator``: the alignment's
    and the aided navigation's, and every verb they call, 20 s cold), which the warm-up's
    second study (the first with aids) needs; then the strapdown (one state and many), the
    IMU corruption, the aids' measurement, the ES-KF's predict and update, the INS
    correction, the covariance's step means and closed loop, the coarse alignment's
    quaternion chain.  Run beside
    ``warm_compiled_kernels`` in a process of its own (``pytest_sessionstart``), on the core
    the warm-up leaves idle: the main warm-up then loads them from the cache instead of
    compiling them on its own path.  What it computes is thrown away."""
    from insbench.estimation import filters as filt, measurements as meas
    from insbench.ins import strapdown as sd
    from insbench.sensors import imu_errors as ie
    n, n_f = 4, errormodel.N_NAV + 6
    x = sd.initial_state(LAT, 0.0, 0.0, np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0]))
    dtheta, dv = np.full((n, 3), 1e-6), np.tile([0.0, 0.0, -0.098], (n, 1))
    vert = sd.HOLD.kernel_args(0.0)
    _warm_navigator(x, dtheta, dv, vert, n_f)  # first: the main warm-up's second study needs them
    sd.integrate(x.copy(), dtheta, dv, 0.01, 2, np.empty((2, sd.N_OUT)), *vert)
    sd.integrate_many(np.array([x, x]), dtheta, dv, 0.01, np.zeros((2, 2, 3)), *vert)
    coef = np.zeros((2, 5, 3))
    ie.corrupt_chunk(dtheta, dv, 0.01, np.stack([np.eye(3)] * 2), np.zeros((2, 3)), coef,
                     np.zeros(ie.N_ERR_STATE), np.random.default_rng(0), np.empty((n, 3)), np.empty((n, 3)))
    value = np.array([LAT, 0.0, 0.0])
    for kind in range(len(meas.KIND_SIZE)):
        meas.measure_into(kind, x, value, np.zeros(3), 0.01, np.zeros(3), np.zeros((3, n_f)))
    xf, P = np.zeros(n_f), np.eye(n_f)
    filt.kf_predict(xf, P, np.eye(n_f), np.zeros((n_f, n_f)))
    H = np.zeros((3, n_f))
    H[0, 6], H[1, 7], H[2, 8] = 1.0, 1.0, 1.0
    filt.kf_update(xf, P, np.ones(3), H, np.ones(3))
    filt.cholesky_solve_rows(np.eye(3), np.ones((1, 3)), np.empty((1, 3)))
    sd.correct_state(x, np.zeros(3), np.zeros(3), np.zeros(3))
    from insbench.ins import coarse
    coarse._chain(np.tile([1.0, 0.0, 0.0, 0.0], (2, 1)), np.empty((2, 4)))
    C, w3 = np.tile(np.eye(3), (2, 1, 1)), np.zeros((2, 3))
    errormodel._step_means(C, w3, dtheta[:2], dv[:2], 0.1, 1, C, w3, np.empty((2, 3, 3)),
                           np.empty((2, 3)), *[np.empty((2, 3, 3, 3)) for _ in range(3)])
    nz, m = 2 * n_f, 3
    Pz, M0, B, K = np.eye(nz), np.eye(nz), np.zeros((nz, n_f)), np.zeros((n_f, m))
    closed_loop.joint_predict(Pz, np.eye(n_f), np.eye(n_f), np.zeros((n_f, n_f)))
    closed_loop.joint_update(Pz, M0, B, np.arange(n_f), K, H, np.eye(m), np.empty((nz, nz)),
                             np.empty((nz, m)))
    closed_loop.joint_feedback(Pz, M0)


def _warm_navigator(x, dtheta, dv, vert, n_f):
    """``warm_leaf_kernels``' part for the navigator's two phase loops (``_align_kernel``,
    ``_navigate_kernel`` and the verbs they call), each argument of the type the engine
    passes: per-run rows of batch arrays, named tuples of C-contiguous arrays, int64 index
    arrays, Python ints for the block sizes."""
    from insbench.runs import navigator as nv
    from insbench.sensors import imu_errors as ie
    from insbench.sensors.imu_errors import ImuSpec
    spec = ImuSpec.from_field_units(gyro_bias_dph=0.001, arw_dpsh=0.001, accel_bias_ug=30)
    rng = np.random.default_rng(0)
    err = ie.draw(spec, [rng])
    runs, J, m, block = 1, 2, 4, dtheta.shape[0] // 2
    xs, P = np.array([x] * runs), np.array([np.eye(n_f)] * runs)
    imu = nv.ImuRun(*ie.kernel_args(err, 0, 0.1), np.zeros((runs, ie.N_ERR_STATE))[0],
                    np.zeros((runs, 2, 3))[0])
    fb, fed_back, xf = np.array([-1, -1], dtype=np.int64), np.ones(n_f, dtype=bool), np.zeros((runs, n_f))
    gains = nv.Gains(np.array([np.eye(n_f)] * J), np.zeros((J, n_f, m)), np.zeros((m, n_f)))
    refs = nv.References(np.zeros((J, 4)), np.zeros((J, m)), np.ones(4)[:m])
    out = nv.AlignOut(np.empty((runs, J, 4))[0], np.empty((runs, J, n_f))[0], np.empty((runs, J, m))[0], xf[0])
    nv._align_kernel(xs[0], dtheta, dv, 0.1, block, imu, rng, gains, refs, fb, fed_back, vert, out)
    from insbench.estimation import filters as filt_mod
    lay = errormodel.StateLayout.from_spec(spec, blocks=("b_g", "b_a"))
    assert lay.n == n_f
    estimate = filt_mod.estimate_model(lay, spec, strapdown.HOLD, 1.0)
    filt = nv.FilterRun(xf[0], P[0], fed_back, fb)
    nv._align_estimate_kernel(xs[0].copy(), dtheta, dv, 0.1, block, imu, rng, estimate, gains.H,
                              np.ones(m), refs, filt, vert, out)
    model = nv.Model(np.array([np.eye(n_f)]), np.zeros((1, n_f, n_f)), np.zeros(J, dtype=np.int64),
                     estimate, False)
    aid = nv.AidSchedule(np.array([0], dtype=np.int64), np.full((1, J), -1, dtype=np.int64),
                         np.zeros((1, 3)), np.zeros(1, dtype=np.int64), np.zeros((1, 3)),
                         np.ones((1, 3)), np.zeros(1, dtype=np.int64))
    n_aid, judged = measurements.KIND_SIZE[0], np.arange(errormodel.N_NAV, dtype=np.int64)
    k = len(judged)
    widths = dict(nav=strapdown.N_OUT, var=errormodel.N_NAV, nu=n_aid, P=k * k, nis=1, nun=1, x=k, comp=6)
    rec = tuple(np.empty((runs, J, widths[f]))[0] for f in nv.Records.KERNEL_ORDER)
    nv._navigate_kernel(xs[0], dtheta, dv, 0.1, block, block, imu, rng, model, filt, aid, judged,
                        vert, rec)


def drop_stale_numba_cache(package=ROOT / "insbench"):
    """Delete numba's cache of ``package`` unless it was built from these very sources.

    numba keys a cached kernel on its own file only: after an edit of a function it calls in
    another module (``filters.kf_update`` inside ``navigator._navigate_kernel``), the cached caller
    still runs the old callee, and a test would judge code that is no longer there.  The
    cache is kept while the sha256 of every source file of the package matches the stamp
    left beside it (``__pycache__/numba-sources.sha256``), else removed and the stamp renewed."""
    from insbench.studies.covariance_cache import sources_sha256
    digest = sources_sha256(package)
    stamp = package / "__pycache__" / "numba-sources.sha256"
    if stamp.is_file() and stamp.read_text() == digest:
        return
    for path in list(package.rglob("*.nbi")) + list(package.rglob("*.nbc")):
        path.unlink(missing_ok=True)
    stamp.parent.mkdir(exist_ok=True)
    stamp.write_text(digest)


def pytest_sessionstart(session):
    """In the controlling process, first: numba's cache dropped if it is not of these sources
    (``drop_stale_numba_cache``).  Under pytest-xdist (``-n``), before the workers start: one
    BLAS thread for the workers and every process they start (the environment they inherit;
    in a worker numpy is loaded before this file), as insbench's own worker processes have
    (``runs.executors.SINGLE_THREADED_BLAS``), since the two workers already fill the two
    cores (two-thread BLAS pools spinning beside the other worker made covariance-heavy tests
    2-9x slower, measured); then numba's cache warmed once (``warm_compiled_kernels``, with
    ``warm_leaf_kernels`` beside it in a process of its own).  The workers, and a run without
    xdist, compile what is left as they go."""
    config = session.config
    if getattr(config, "workerinput", None) is None:
        drop_stale_numba_cache()
    if getattr(config, "workerinput", None) is None and getattr(config.option, "numprocesses", None):
        from insbench.runs.executors import SINGLE_THREADED_BLAS
        for name in SINGLE_THREADED_BLAS:
            os.environ.setdefault(name, "1")
        leaves = subprocess.Popen(  # beside the warm-up, on the other core
            [sys.executable, "-c", "import sys; sys.path.insert(0, sys.argv[1]); "
             "import conftest; conftest.warm_leaf_kernels()", str(ROOT / "tests")],
            env={**os.environ, "PYTHONPATH": str(ROOT)}, stdout=subprocess.DEVNULL)
        try:
            warm_compiled_kernels()
        finally:
            leaves.wait()


#: each test's measured seconds (setup, call and teardown), by node id: the order in which the
#: xdist workers are handed their work (``order_by_cost``); rewritten by a run with
#: ``--store-durations``.  A test not in it counts ``DEFAULT_COST_S``.
DURATIONS = ROOT / "tests" / "durations.json"
DEFAULT_COST_S = 1.0


def pytest_addoption(parser):
    parser.addoption("--store-durations", action="store_true",
                     help=f"write each test's measured seconds to {DURATIONS.relative_to(ROOT)} "
                          f"(the order of the xdist workers' work: conftest.order_by_cost)")


_measured = {}


def pytest_runtest_logreport(report):
    """Each test's seconds, summed over its phases (for ``--store-durations``)."""
    nodeid = report.nodeid.split("@", 1)[0]  # (xdist names a grouped test "<id>@<group>")
    _measured[nodeid] = _measured.get(nodeid, 0.0) + report.duration


def pytest_sessionfinish(session):
    """With ``--store-durations``, in the controlling process: the measured seconds written."""
    config = session.config
    if config.getoption("store_durations") and getattr(config, "workerinput", None) is None:
        DURATIONS.write_text(json.dumps({k: round(v, 2) for k, v in sorted(_measured.items())},
                                        indent=0) + "\n")


def order_by_cost(items, durations):
    """``items`` reordered so that the xdist workers take the most expensive work first (the
    longest-processing-time rule: with the long tests handed out first, the last ones to
    finish are short, and neither worker idles at the end while the other runs a 70 s test).
    A unit of work is an xdist group (its tests stay together, in their order) or a test;
    its cost the sum of its tests' ``durations``.  The order changes no test's result: each
    test is independent of the others (and of the worker it lands on)."""
    cost, first = {}, {}
    for i, item in enumerate(items):
        unit = _work_unit(item)
        cost[unit] = cost.get(unit, 0.0) + durations.get(item.nodeid, DEFAULT_COST_S)
        first.setdefault(unit, i)
    return sorted(items, key=lambda item: (-cost[_work_unit(item)], first[_work_unit(item)]))


def _work_unit(item):
    mark = item.get_closest_marker("xdist_group")
    return f"@{mark.args[0]}" if mark is not None else item.nodeid


def pytest_collection_modifyitems(config, items):
    """Tests that share a module- or session-scoped fixture of this suite run on one
    pytest-xdist worker (``--dist loadgroup``; the README's test command), so that the
    fixture's study is computed once, not once per worker; every other test goes wherever
    there is room.  In an xdist worker (which collects for the scheduler) the most
    expensive work first (``order_by_cost``; the scheduler keeps this order:
    ``--no-loadscope-reorder``).  Without xdist the marks do nothing and the order is
    the files'."""
    for item in items:
        info = getattr(item, "_fixtureinfo", None)
        if info is None:
            continue
        shared = sorted(
            f"{defs[-1].baseid or 'conftest'}::{name}"
            for name, defs in info.name2fixturedefs.items()
            if defs and defs[-1].scope in ("module", "session")
            and str(getattr(defs[-1].func, "__module__", "")).startswith(("test_", "conftest")))
        if shared:
            item.add_marker(pytest.mark.xdist_group(shared[0]))
    if getattr(config, "workerinput", None) is not None:
        durations = json.loads(DURATIONS.read_text()) if DURATIONS.is_file() else {}
        items[:] = order_by_cost(items, durations)


@pytest.fixture
def lat():
    return LAT


def recorded_chunks(path):
    """{entity path: [chunks]} of a recording, read back with rerun's own reader."""
    import rerun as rr
    out = {}
    for ch in rr.chunk.RrdReader(str(path)).stream():
        out.setdefault(ch.entity_path, []).append(ch)
    return out


def recorded_scalars(chunks):
    """(times [s] on the recordings' timeline, values (rows, k)) of the temporal Scalars
    chunks of one entity, in time order; a gap (a null) as NaN."""
    import numpy as np
    from insbench.outputs.recording import TIMELINE
    t, v = [], []
    for ch in chunks:
        if ch.is_static:
            continue
        rb = ch.to_record_batch()
        t.append(np.asarray(rb.column(TIMELINE).to_numpy(zero_copy_only=False), dtype="timedelta64[ns]")
                 .astype(np.int64) / 1e9)
        v.append(np.array([[np.nan if x is None else x for x in row]
                           for row in rb.column("Scalars:scalars").to_pylist()], dtype=float))
    order = np.argsort(np.concatenate(t), kind="stable")
    return np.concatenate(t)[order], np.concatenate(v)[order]


def tiny_scenario(tmp_path, runs=6, nav_h=12.0, rate=100.0, batch=1, align_h=0.25):
    """Table 4 row 3 shortened (and written to ``tmp_path/tiny.yaml``): (Scenario, path)."""
    sc = scenario.load(ROOT / "scenarios/table4/row3_turn90_every_2h.yaml")
    sc = sc.model_copy(update={
        "imu": sc.imu.model_copy(update={"rate_hz": rate}),
        "navigation": sc.navigation.model_copy(update={"duration_h": nav_h}),
        "alignment": sc.alignment.model_copy(update={"duration_h": align_h}),
        "analysis": sc.analysis.model_copy(update={"runs": runs, "batch_runs": batch}),
    })
    path = Path(tmp_path) / "tiny.yaml"
    path.write_text(yaml.safe_dump(sc.model_dump(mode="json")))
    return sc, path


def dask_processes(root):
    """An external dask scheduler on a free loopback port and one worker under its nanny, as
    processes: (address, scheduler Popen, nanny Popen).  The caller kills both."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    env = {**os.environ, "PYTHONPATH": str(root)}
    quiet = dict(stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
    address = f"tcp://127.0.0.1:{port}"
    sched = subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler", "--host",
                              "127.0.0.1", "--port", str(port), "--no-dashboard"], **quiet)
    nanny = subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker", address,
                              "--nworkers", "1", "--nthreads", "1", "--no-dashboard"], **quiet)
    return address, sched, nanny


# ------------------------------------------------------------------ aided navigation, shared
# (the aided tests of tests/runs, tests/estimation and tests/studies)

from insbench import earth  # noqa: E402
from insbench.estimation import alignment, closed_loop, errormodel, filters, measurements  # noqa: E402
from insbench.ins import strapdown  # noqa: E402
from insbench.runs import run  # noqa: E402
from insbench.sensors import aids, imu_errors  # noqa: E402
from insbench.timing import Timing  # noqa: E402
from insbench.truth.motions import after_alignment  # noqa: E402
from insbench.truth.trajectory import MotionProfile, Trajectory  # noqa: E402
import numpy as np  # noqa: E402

#: the aided tests' alignment: 10 min, the first 5 coarse, the ES-KF's default states
AIDED_CONFIG = alignment.AlignmentConfig(duration=600.0, coarse=300.0, filter_states=None)


def aided_runs(spec, gnss, hours, runs, rate_hz, interval, seed=0, told=None, config=AIDED_CONFIG,
          with_covariance=False, factory=filters.ErrorStateKF, tuning=filters.Tuning(),
          contract=None, workers=None):
    """``runs`` runs aligned (``config``) at rest at the paper's latitude, then navigated for
    ``hours`` at ``rate_hz`` aided by the GNSS of ``gnss`` (``told``: its measurement model,
    default ``GnssPosition``) every ``interval`` s, by the ES-KF or ``factory``'s filter (held
    to ``contract``, on ``workers`` threads); with the closed-loop covariance too
    (``with_covariance``).  Shared by the aided tests."""
    traj = Trajectory(after_alignment(MotionProfile(lat=LAT), config.duration))
    timing = Timing.for_alignment(config, 1.0 / rate_hz, 60.0, hours * 3600.0)
    ss = np.random.SeedSequence(seed).spawn(runs)
    imu = [np.random.default_rng(s.spawn(3)[0]) for s in ss]
    aid = [np.random.default_rng(s.spawn(3)[1]) for s in ss]
    span = (config.duration, config.duration + hours * 3600.0)
    at = aids.truth_at_epochs(gnss.rate_hz, traj, *span)
    recs = [aids.simulate_gnss(gnss, traj, np.random.default_rng(s.spawn(3)[2]), *span, at)
            for s in ss]
    model = told or measurements.GnssPosition
    res = run.align_and_navigate(traj, spec, imu_errors.draw(spec, imu), imu, aid, config, timing,
                                 navigation_aids=lambda r, lay: [model(lay, recs[r])],
                                 navigation_interval=interval, filter_factory=factory,
                                 tuning=tuning, contract=contract, workers=workers)
    if not with_covariance:
        return res
    cres = closed_loop.aided_navigation(traj, errormodel.StateLayout.from_spec(spec), spec, res.seq,
                                        timing, interval, [model(res.seq.layout_f, recs[0])],
                                        strapdown.HOLD, tuning)
    return res, cres


def rms_vs_sigma(res, t, cres=None):
    """(Monte-Carlo RMS, the filter's RMS sigma, the covariance's) of the horizontal error
    at t, north and east pooled [m]."""
    k = int(np.argmin(np.abs(res.truth[:, 0] - t)))
    e = res.errors()
    lat = res.truth[k, 1]
    R_N, R_E = earth.radii(lat)
    sig_n = np.sqrt(res.nav_var[:, k, 0]) * R_N
    sig_e = np.sqrt(res.nav_var[:, k, 1]) * R_E * np.cos(lat)
    rms = np.sqrt(np.mean(np.concatenate([e["north"][:, k] ** 2, e["east"][:, k] ** 2])))
    sigma = np.sqrt(np.mean(np.concatenate([sig_n**2, sig_e**2])))
    if cres is None:
        return rms, sigma
    kc = int(np.argmin(np.abs(cres.t - t)))
    assert cres.t[kc] == res.truth[k, 0]
    return rms, sigma, np.sqrt(0.5 * (cres.P_ne[kc, 0, 0] + cres.P_ne[kc, 1, 1]))
