"""Monte-Carlo runner: batches of align-then-navigate runs, local processes or dask, resumable.

Reproducibility: run i draws everything from ``SeedSequence(seed, spawn_key=(i, 0))``
(IMU errors) and ``(i, 1)`` (aiding noise) -- the children ``SeedSequence(seed).spawn``
would give -- so a run's numbers depend on its index only, not on the batch it is in,
the number of workers, or the order batches finish.

Storage (``out/``): each finished batch is written at once to ``runs/batch_<first>_<last>.npz``
(temporary name, then renamed) with the scenario hash and a checksum of its arrays; a
rerun verifies and keeps those and computes only what is missing or damaged.  The
per-run histories are kept decimated (``outputs.decimation_s``), never at the IMU or
output rate.  At the end: ``envelopes.parquet`` (per epoch and series: mean, std and
the scenario's percentiles), ``runs.parquet`` (per run: TRMS, final and maximum radial
error), ``scenario.yaml`` and ``scenario.sha256``, ``summary.json``.
"""

from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
import hashlib
import json
import multiprocessing
import os
from pathlib import Path
import sys

import numpy as np
import pandas as pd

from . import imu_model, metrics, run as run_mod, units as u
from .scenario import Scenario

SERIES = ("north", "east", "radial", "v_N", "v_E", "phi_N", "phi_E", "phi_D")
FORMAT = 2  # batch file format version
ALIGN_EVERY = 10  # alignment updates between stored attitude errors


class OutputError(RuntimeError):
    """The output directory cannot be used (one-line message)."""


class RunInterrupted(RuntimeError):
    """The batch stopped before the end (signal, dead worker, lost scheduler); what finished is
    on disk and a rerun resumes.  ``kept`` and ``total`` count runs."""

    def __init__(self, why, kept, total, out):
        super().__init__(f"{why}; {kept} of {total} runs are kept in {out}; run the same command "
                         f"again to resume")
        self.kept, self.total = kept, total


def run_streams(seed, i):
    """(imu, aiding) Generators of run i."""
    return (np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(i, 0))),
            np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(i, 1))))


def run_batch(scenario_json, run_ids, threads=1, chunk_s=600.0):
    """Simulate the runs ``run_ids`` of a scenario (given as JSON); returns a dict of arrays.

    The numbers do not depend on ``threads`` or ``chunk_s`` (the integration chunk)."""
    sc = Scenario.model_validate_json(scenario_json)
    traj, spec, config = sc.trajectory(), sc.imu_spec(), sc.alignment_config()
    streams = [run_streams(sc.analysis.seed, i) for i in run_ids]
    imu = [s[0] for s in streams]
    aid = [s[1] for s in streams]
    errors = imu_model.draw(spec, imu)
    res = run_mod.align_and_navigate(traj, spec, errors, imu, aid, config,
                                     sc.navigate_s, sc.dt, sc.out_every, workers=threads,
                                     chunk_s=chunk_s, run_ids=run_ids)
    e = res.errors()
    every = int(round(sc.outputs.decimation_s / sc.imu.output_interval_s))
    phi = e["phi"]
    hist = dict(north=e["north"], east=e["east"], radial=e["radial"], v_N=e["v_N"], v_E=e["v_E"],
                phi_N=phi[..., 0], phi_E=phi[..., 1], phi_D=phi[..., 2])
    hist["lat"], hist["lon"] = res.nav[..., 1], res.nav[..., 2]
    out = {k: np.ascontiguousarray(v[:, ::every]) for k, v in hist.items()}
    out["t"] = res.truth[::every, 0] - config.duration
    out["truth_lat"], out["truth_lon"] = res.truth[::every, 1], res.truth[::every, 2]
    # the fine alignment's attitude errors, every ALIGN_EVERY updates
    out["align_t"] = res.seq.t[ALIGN_EVERY - 1::ALIGN_EVERY]
    out["align_phi"] = np.ascontiguousarray(res.align.phi[:, ALIGN_EVERY - 1::ALIGN_EVERY])
    out["run"] = np.asarray(run_ids, dtype=np.int64)
    out["trms"] = metrics.trms(e["north"], e["east"])
    out["final_radial"] = e["radial"][:, -1]
    out["max_radial"] = e["radial"].max(axis=1)
    # the run's drawn sensor constants, for analyses conditioned on them
    out["b_g"], out["b_a"] = errors.b_g, errors.b_a
    out["K_g"], out["K_a"] = errors.K_g, errors.K_a
    return out


def _checksum(arrays):
    h = hashlib.sha256()
    for k in sorted(arrays):
        h.update(k.encode())
        h.update(np.ascontiguousarray(arrays[k]).tobytes())
    return h.hexdigest()


def _write_atomic(path: Path, write):
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    write(tmp)
    os.replace(tmp, path)


def save_batch(path: Path, result, sha):
    meta = np.array(json.dumps({"format": FORMAT, "scenario_sha256": sha,
                                "checksum": _checksum(result)}))
    def write(p):
        with open(p, "wb") as f:
            np.savez(f, meta=meta, **result)
    _write_atomic(path, write)


def load_batch(path: Path, sha, run_ids):
    """The batch's arrays, or None if missing, damaged, of another scenario or other runs."""
    try:
        with np.load(path, allow_pickle=False) as z:
            meta = json.loads(str(z["meta"]))
            arrays = {k: z[k] for k in z.files if k != "meta"}
    except Exception:
        return None
    if (meta.get("format") != FORMAT or meta.get("scenario_sha256") != sha
            or meta.get("checksum") != _checksum(arrays)
            or list(arrays.get("run", [])) != list(run_ids)):
        return None
    return arrays


def load_results(out: Path):
    """(Scenario, batch results in run order) of a finished Monte-Carlo in ``out``, read only.

    Raises OutputError (one line) unless ``out`` holds a scenario and sound batch files
    covering each of its runs exactly once."""
    from .scenario import ScenarioError, load
    out = Path(out)
    try:
        sc = load(out / "scenario.yaml")
    except ScenarioError as e:
        raise OutputError(f"{out}: no results here ({e})") from None
    sha = sc.sha256()
    marker = out / "scenario.sha256"
    if not marker.is_file() or marker.read_text().strip() != sha:
        raise OutputError(f"{out}: scenario.yaml does not match scenario.sha256; rerun "
                          f"`insbench run` to rebuild the results")
    results = []
    for f in sorted((out / "runs").glob("batch_*.npz")):
        try:
            with np.load(f, allow_pickle=False) as z:
                ids = list(z["run"])
        except Exception:
            continue
        got = load_batch(f, sha, ids)
        if got is not None:
            results.append(got)
    results.sort(key=lambda r: int(r["run"][0]))
    have = [int(i) for r in results for i in r["run"]]
    if have != list(range(sc.analysis.runs)):
        raise OutputError(f"{out}: the batch files hold {len(set(have))} of "
                          f"{sc.analysis.runs} runs (or some twice); run `insbench run` on "
                          f"{out / 'scenario.yaml'} to complete them")
    return sc, results


def batches(runs, size):
    return [list(range(i, min(i + size, runs))) for i in range(0, runs, size)]


def _batch_path(out: Path, ids):
    return out / "runs" / f"batch_{ids[0]:06d}_{ids[-1]:06d}.npz"


def check_output_dir(out):
    """Refuse, before any work, an output directory that cannot be created or written:
    ``out`` must be a directory or not exist, and its nearest existing ancestor a writable
    directory.  Raises OutputError (one line); writes nothing."""
    out = Path(out)
    try:
        path = out.resolve()
    except (OSError, RuntimeError) as e:
        raise OutputError(f"{out}: cannot resolve the output directory ({e})") from None
    if path.exists() and not path.is_dir():
        raise OutputError(f"{out}: exists and is not a directory")
    parent = path
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise OutputError(f"{out}: cannot create the output directory: {parent} is not a directory")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise OutputError(f"{out}: cannot create the output directory: {parent} is not writable")


def check_scheduler(address, timeout=3.0):
    """Refuse a dask scheduler address where nothing answers, in at most ``timeout`` seconds
    and before anything is written (OutputError, one line)."""
    import socket
    from urllib.parse import urlsplit
    try:
        u_ = urlsplit(address)
        host, port = u_.hostname, u_.port
    except ValueError:
        host = port = None
    if not host or not port:
        raise OutputError(f"dask scheduler address {address!r}: expected tcp://HOST:PORT")
    try:
        with socket.create_connection((host, port), timeout=timeout):
            pass
    except OSError:
        raise OutputError(f"no dask scheduler answers at {address}") from None


def prepare_output(out: Path, sc: Scenario, force=False):
    """Create ``out`` for this scenario; refuse one holding another scenario's results."""
    sha = sc.sha256()
    marker = out / "scenario.sha256"
    if marker.exists():
        old = marker.read_text().strip()
        if old != sha and not force:
            raise OutputError(f"{out}: holds results of another scenario (sha256 {old[:12]}, this "
                              f"one {sha[:12]}); choose another --out or pass --force")
        if old != sha:
            for f in (out / "runs").glob("batch_*.npz"):
                f.unlink()
    try:
        (out / "runs").mkdir(parents=True, exist_ok=True)
        _write_atomic(out / "scenario.yaml", lambda p: p.write_text(_yaml(sc)))
        _write_atomic(marker, lambda p: p.write_text(sha + "\n"))
    except OSError as e:
        raise OutputError(f"{out}: cannot write the results: {e.strerror or e}") from None
    return sha


def _yaml(sc):
    import yaml
    return yaml.safe_dump(sc.model_dump(mode="json"), sort_keys=False)


@dataclass
class MonteCarloResult:
    runs: pd.DataFrame  # per run
    envelopes: pd.DataFrame  # per epoch and series
    trms_m: float  # ensemble TRMS
    trms_stderr_m: float

    @property
    def n(self):
        return len(self.runs)


def _executor(kind, workers):
    if kind == "processes":
        if workers == 1:
            return None
        return ProcessPoolExecutor(max_workers=workers,
                                   mp_context=multiprocessing.get_context("spawn"))
    import logging
    from dask.distributed import Client, LocalCluster
    # dask reports a lost scheduler itself, with tracebacks, on stderr; insbench says it in
    # one line (RunInterrupted), so keep dask's own client logging to critical errors
    for name in ["distributed"] + [n for n in logging.root.manager.loggerDict
                                   if n.startswith("distributed.")]:
        logging.getLogger(name).setLevel(logging.CRITICAL)
    if kind == "local":
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, host="127.0.0.1",
                               dashboard_address=None, processes=True)
        return Client(cluster)
    return Client(kind, timeout="10s")


@dataclass
class Job:
    """One scenario's Monte-Carlo: its batches still to run and those already on disk."""
    sc: Scenario
    out: Path
    sha: str
    todo: list
    done: dict

    @property
    def text(self):
        return self.sc.canonical_json()


def prepare_job(sc: Scenario, out, workers, batch_size=None, force=False):
    """Check/create the output directory and find which batches exist and are sound."""
    out = Path(out)
    runs = sc.analysis.runs
    sha = prepare_output(out, sc, force)
    # large batches: every run of a batch shares one truth trajectory
    size = batch_size or sc.analysis.batch_runs or max(1, min(64, -(-runs // workers)))
    job = Job(sc, out, sha, [], {})
    for ids in batches(runs, size):
        got = load_batch(_batch_path(out, ids), sha, ids)
        if got is None:
            job.todo.append(ids)
        else:
            job.done[ids[0]] = got
    return job


def execute(jobs, workers, cluster="processes", progress=True):
    """Run every job's missing batches on one executor, saving each batch as it finishes."""
    tasks = [(job, ids) for job in jobs for ids in job.todo]
    bar = _progress(len(tasks), sum(len(ids) for _, ids in tasks), progress)

    def finish(job, ids, res):
        save_batch(_batch_path(job.out, ids), res, job.sha)
        job.done[ids[0]] = res
        job.todo.remove(ids)
        bar.update(len(ids))
    ex = _executor(cluster, workers) if tasks else None
    ok = False
    try:
        if ex is None:
            for job, ids in tasks:
                finish(job, ids, run_batch(job.text, ids, threads=workers))
        elif cluster == "processes":
            futures = {ex.submit(run_batch, job.text, ids): (job, ids) for job, ids in tasks}
            for f in as_completed(futures):
                finish(*futures[f], f.result())
        else:
            _dask_execute(ex, tasks, finish)
        ok = True
    except KeyboardInterrupt:
        raise _interrupted("interrupted", jobs) from None
    except BrokenProcessPool:
        raise _interrupted("a worker process died", jobs) from None
    except _ClusterLost as e:
        raise _interrupted(f"lost the dask cluster ({e})", jobs) from None
    finally:
        bar.close()
        _close(ex, cluster, ok)


class _ClusterLost(Exception):
    pass


def _dask_execute(client, tasks, finish):
    import asyncio
    import concurrent.futures
    from dask.distributed import as_completed as dask_completed
    from distributed.client import FutureCancelledError
    lost = (OSError, TimeoutError, asyncio.CancelledError, concurrent.futures.CancelledError,
            FutureCancelledError)
    try:
        futures = client.map(run_batch, [job.text for job, _ in tasks], [ids for _, ids in tasks],
                             pure=False)
        index = {f.key: t for f, t in zip(futures, tasks)}
        for f in dask_completed(futures):
            finish(*index[f.key], f.result())
    except lost as e:  # the scheduler or its workers went away
        raise _ClusterLost(type(e).__name__) from None


def _interrupted(why, jobs):
    kept = sum(len(r["run"]) for j in jobs for r in j.done.values())
    total = sum(j.sc.analysis.runs for j in jobs)
    return RunInterrupted(why, kept, total, ", ".join(str(j.out) for j in jobs[:3])
                          + (" ..." if len(jobs) > 3 else ""))


def _close(ex, cluster, ok=True):
    if ex is None:
        return
    if cluster == "processes":
        if not ok:  # do not wait for batches in flight: stop the workers
            for p in list(getattr(ex, "_processes", {}).values()):
                p.terminate()
        ex.shutdown(wait=ok, cancel_futures=True)
        return
    cl = getattr(ex, "cluster", None)
    try:
        ex.close(timeout=5 if ok else 1)
        if cluster == "local" and cl is not None:
            cl.close(timeout=5 if ok else 1)
    except Exception:  # a cluster already gone cannot be closed more
        pass


def simulate(sc: Scenario, out: Path, workers=None, cluster="processes", batch_size=None,
             progress=True, force=False):
    """Run (or resume) the scenario's Monte-Carlo; returns a :class:`MonteCarloResult`.

    cluster: "processes" (local worker processes), "local" (a dask LocalCluster on
    127.0.0.1, no dashboard) or a dask scheduler address "tcp://host:port".
    """
    workers = workers or sc.analysis.workers or os.cpu_count() or 1
    job = prepare_job(sc, out, workers, batch_size, force)
    execute([job], workers, cluster, progress)
    return finish_job(job)


def finish_job(job: Job):
    return summarise(job.sc, [job.done[k] for k in sorted(job.done)], job.out)


class _NoBar:
    def update(self, n):
        pass

    def close(self):
        pass


def _progress(n_batches, runs, enabled):
    if not enabled or not n_batches or not sys.stderr.isatty():
        return _NoBar()
    from tqdm import tqdm
    return tqdm(total=runs, unit="run", desc="Monte-Carlo", file=sys.stderr)


def summarise(sc: Scenario, results, out: Path = None):
    """Per-epoch envelopes and per-run summaries from batch results (in run order)."""
    t = results[0]["t"]
    runs_df = pd.DataFrame({
        "run": np.concatenate([r["run"] for r in results]),
        "trms_m": np.concatenate([r["trms"] for r in results]),
        "final_radial_m": np.concatenate([r["final_radial"] for r in results]),
        "max_radial_m": np.concatenate([r["max_radial"] for r in results]),
    })
    runs_df["trms_nmi"] = runs_df["trms_m"] / u.NMI
    rows = []
    pct = sc.analysis.percentiles
    for name in SERIES:
        x = np.concatenate([r[name] for r in results])  # (runs, epochs), decimated
        env = {"t_h": t / 3600.0, "series": name, "mean": x.mean(axis=0),
               "std": x.std(axis=0, ddof=1) if len(x) > 1 else np.zeros(len(t))}
        for p, v in zip(pct, np.percentile(x, pct, axis=0)):
            env[f"p{p:g}"] = v
        rows.append(pd.DataFrame(env))
    env_df = pd.concat(rows, ignore_index=True)
    ms = runs_df["trms_m"].to_numpy() ** 2
    trms = float(np.sqrt(ms.mean()))
    se = float(0.5 * trms * ms.std(ddof=1) / ms.mean() / np.sqrt(len(ms))) if len(ms) > 1 else np.nan
    res = MonteCarloResult(runs=runs_df, envelopes=env_df, trms_m=trms, trms_stderr_m=se)
    if out is not None:
        _write_atomic(out / "runs.parquet", lambda p: runs_df.to_parquet(p, index=False))
        _write_atomic(out / "envelopes.parquet", lambda p: env_df.to_parquet(p, index=False))
    return res
