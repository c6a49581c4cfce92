"""Monte-Carlo runner: batches of align-then-navigate runs, local processes or dask, resumable.

Reproducibility: run i draws everything from ``SeedSequence(seed, spawn_key=(i, 0))``
(IMU errors) and ``(i, 1)`` (aiding noise) -- the children ``SeedSequence(seed).spawn``
would give -- so a run's numbers depend on its index only, not on the batch it is in,
the number of workers, or the order batches finish.

Storage (``insbench.storage``): the command owns its results folder (a lock), each
finished batch is written at once to ``runs/batch_<first>_<last>.npz`` (by the local worker
process that made it; dask workers, which may be on other machines, send it back to be
written) and dropped from memory; a rerun finds the finished runs whatever the split that
made them and computes only the others.  The per-run histories are kept decimated (``outputs.decimation_s``),
never at the IMU or output rate.  At the end, from the batch files in bounded memory
(``summarise``): ``envelopes.parquet`` (per epoch and series: mean, std, RMS and the
scenario's percentiles), ``runs.parquet`` (per run: TRMS, final and maximum radial error).

Dead workers: a process-pool worker that dies breaks the pool (``BrokenProcessPool``); a
dask cluster is watched every second and taken as lost when its scheduler goes or no
worker is left for ``NO_WORKER_S``.  Either way the run stops with one line, the finished
runs kept.  Pool workers exit when the main process dies (a watchdog on the parent PID).
"""

import contextlib
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
import multiprocessing
import os
from pathlib import Path
import sys
import time

import numpy as np
import pandas as pd

from . import imu_model, metrics, run as run_mod, storage, strapdown as sd, trajectory as tr
from . import units as u
from .scenario import Scenario
from .storage import OutputError

SERIES = ("north", "east", "radial", "v_N", "v_E", "phi_N", "phi_E", "phi_D")
ALIGN_EVERY = 10  # alignment updates between stored attitude errors
#: a dask cluster with no worker for this long [s] is taken as lost
NO_WORKER_S = 10.0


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
    hist["lat"], hist["lon"] = res.nav[..., sd.O_LAT], res.nav[..., sd.O_LON]
    out = {k: np.ascontiguousarray(v[:, ::every]) for k, v in hist.items()}
    out["t"] = res.truth[::every, tr.T] - config.duration
    out["truth_lat"], out["truth_lon"] = res.truth[::every, tr.LAT], res.truth[::every, tr.LON]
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


def check_scheduler(address, timeout=3.0):
    """Refuse a dask scheduler address where nothing answers, in at most ``timeout`` seconds
    and before anything is written (OutputError, one line)."""
    import socket
    from urllib.parse import urlsplit
    try:
        parts = urlsplit(address)
        host, port = parts.hostname, parts.port
    except ValueError:
        host = port = None
    if not host or not port:
        raise OutputError(f"dask scheduler address {address!r}: expected tcp://HOST:PORT")
    try:
        with socket.create_connection((host, port), timeout=timeout):
            pass
    except OSError:
        raise OutputError(f"no dask scheduler answers at {address}") from None


def batches(ids, size):
    """Contiguous runs of ``ids`` (sorted) cut into batches of at most ``size``."""
    out, cur = [], []
    for i in ids:
        if cur and (i != cur[-1] + 1 or len(cur) == size):
            out.append(cur)
            cur = []
        cur.append(i)
    return out + ([cur] if cur else [])


@dataclass
class MonteCarloResult:
    """A Monte-Carlo summarised.  Histories are decimated, at ``t`` [s from the end of the
    alignment]; ``shown`` holds the first runs' histories (series, lat, lon, align_phi)."""
    runs: pd.DataFrame  # per run
    envelopes: pd.DataFrame  # per epoch and series
    trms_m: float  # ensemble TRMS
    trms_stderr_m: float
    t: np.ndarray
    truth_lat: np.ndarray
    truth_lon: np.ndarray
    align_t: np.ndarray
    shown: dict
    trms_curve_ms: np.ndarray  # ensemble mean of each run's squared TRMS curve, per epoch

    @property
    def n(self):
        return len(self.runs)

    @property
    def run_ids(self):
        return [int(i) for i in self.runs["run"]]

    def envelope(self, series, column):
        """One envelope column of one series, per epoch."""
        e = self.envelopes
        return e.loc[e["series"] == series, column].to_numpy()


class _Pool(ProcessPoolExecutor):
    """Local worker processes that exit when the main process dies (a watchdog thread on the
    parent's PID), so that a SIGKILL leaves no orphans."""

    def __init__(self, workers):
        super().__init__(max_workers=workers, mp_context=multiprocessing.get_context("spawn"),
                         initializer=_watch_parent, initargs=(os.getpid(),))


def _watch_parent(ppid, every=0.5):
    import threading

    def watch():
        while True:
            time.sleep(every)
            if os.getppid() != ppid:
                os._exit(1)
    threading.Thread(target=watch, daemon=True, name="insbench-parent-watch").start()


def _executor(kind, workers):
    if kind == "processes":
        return None if workers == 1 else _Pool(workers)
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
    """One scenario's Monte-Carlo: the folder it owns, the finished batch files it uses and
    the batches still to run."""
    sc: Scenario
    out: Path
    ident: str
    lock: storage.FolderLock
    done: list  # [(path, run ids)] in run order
    todo: list  # [run ids]

    @property
    def text(self):
        return self.sc.canonical_json()

    def kept(self):
        return sum(len(ids) for _, ids in self.done)

    def release(self):
        self.lock.release()


def prepare_job(sc: Scenario, out, workers, batch_size=None, force=False):
    """Own the output directory, record the scenario, and find which of its runs exist (in
    any batch split) and which are to run.  Release the job (``Job.release``) when done."""
    out = Path(out)
    lock = storage.FolderLock(out)
    try:
        ident = storage.prepare(out, sc, force)
        done, missing = storage.select(storage.scan(out, ident), sc.analysis.runs)
    except BaseException:
        lock.release()
        raise
    # large batches: every run of a batch shares one truth trajectory
    size = batch_size or sc.analysis.batch_runs or max(1, min(64, -(-len(missing) // workers)))
    return Job(sc, out, ident, lock, done, batches(missing, size))


@contextlib.contextmanager
def held():
    """A list to prepare jobs into; every job's folder is released on the way out, however
    the block ends."""
    jobs = []
    try:
        yield jobs
    finally:
        for job in jobs:
            if job is not None:
                job.release()


def execute(jobs, workers, cluster="processes", progress=True):
    """Run every job's missing batches on one executor, saving each batch as it finishes
    (the main process keeps none of them)."""
    tasks = [(job, ids) for job in jobs for ids in job.todo]
    bar = _progress(len(tasks), sum(len(ids) for _, ids in tasks), progress)

    def finish(job, ids, res=None):  # res None: the worker saved the batch itself
        if res is not None:
            storage.save_batch(job.out, res, job.ident)
        job.done.append((storage.batch_path(job.out, ids), ids))
        job.done.sort(key=lambda d: d[1][0])
        job.todo.remove(ids)
        bar.update(len(ids))
    ex = _executor(cluster, workers) if tasks else None
    ok = False
    try:
        if ex is None:
            for job, ids in tasks:
                finish(job, ids, run_batch(job.text, ids, threads=workers))
                # (the batch is saved and let go before the next one is computed)
        elif cluster == "processes":
            _pool_execute(ex, tasks, finish)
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


def run_and_save(scenario_json, run_ids, out, ident):
    """A local worker's task: simulate the runs and save their batch file itself, so that
    only the run ids travel back to the main process (whose memory then holds no batch)."""
    storage.save_batch(Path(out), run_batch(scenario_json, run_ids), ident)
    return run_ids


def _pool_execute(ex, tasks, finish):
    futures = {ex.submit(run_and_save, job.text, ids, str(job.out), job.ident): (job, ids)
               for job, ids in tasks}
    pending = set(futures)
    while pending:
        done, pending = wait(pending, return_when=FIRST_COMPLETED)
        for f in done:
            f.result()  # raises what the worker raised
            finish(*futures.pop(f))


class _ClusterLost(Exception):
    pass


def _dask_execute(client, tasks, finish):
    """Map the batches, save each as it finishes, and watch the cluster: a scheduler that
    goes away, or no worker for ``NO_WORKER_S`` seconds (a worker killed with its nanny),
    stops the run (``_ClusterLost``)."""
    import asyncio
    import concurrent.futures
    from dask.distributed import wait as dask_wait
    from distributed.client import FutureCancelledError
    lost = (OSError, asyncio.CancelledError, concurrent.futures.CancelledError,
            FutureCancelledError)
    try:
        futures = client.map(run_batch, [job.text for job, _ in tasks], [ids for _, ids in tasks],
                             pure=False)
        index = dict(zip(futures, tasks))
        pending, since = set(futures), None
        while pending:
            try:
                done, pending = dask_wait(pending, timeout=1.0, return_when="FIRST_COMPLETED")
            except TimeoutError:  # nothing finished in the last second: is anyone working?
                if client.scheduler_info().get("workers"):
                    since = None
                elif since is None:
                    since = time.monotonic()
                elif time.monotonic() - since > NO_WORKER_S:
                    raise _ClusterLost(f"no dask worker for {NO_WORKER_S:g} s") from None
                continue
            for f in done:
                finish(*index.pop(f), f.result())
    except lost as e:  # the scheduler or its workers went away
        raise _ClusterLost(type(e).__name__) from None


def _interrupted(why, jobs):
    kept = sum(j.kept() for j in jobs)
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
    try:
        execute([job], workers, cluster, progress)
        return finish_job(job)
    finally:
        job.release()


def load_result(out, complete=True):
    """(Scenario, MonteCarloResult or None) of the finished runs in ``out``, read only.

    ``complete``: raise OutputError (one line) unless every run of the scenario is there."""
    out = Path(out)
    sc = storage.load_scenario(out)
    ident = sc.run_identity()
    selected, missing = storage.select(storage.scan(out, ident), sc.analysis.runs)
    if complete and missing:
        raise OutputError(f"{out}: the batch files hold {sc.analysis.runs - len(missing)} of "
                          f"{sc.analysis.runs} runs; run `insbench run` on "
                          f"{out / 'scenario.yaml'} to complete them")
    return sc, (summarise(sc, out, selected, ident) if selected else None)


def finish_job(job: Job, shown=5):
    """Summarise a finished job from its batch files and write the parquet files."""
    return summarise(job.sc, job.out, job.done, job.ident, write=True, shown=shown)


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


def summarise(sc: Scenario, out: Path, selected, ident, write=False, shown=5):
    """Per-run summaries, per-epoch envelopes and what a recording or report draws, from the
    selected batch files (``storage.select``), in memory that does not grow with the runs.

    Pass 1 reads the batch files memory-mapped, a run at a time: per-run scalars, the
    first ``shown`` runs' histories, the ensemble TRMS curve (summed in run order).  Pass 2
    reads each series in epoch chunks of every file, memory-mapped (``storage.CHUNK_BYTES``
    for all runs at once), for the mean, the standard deviation and the exact percentiles
    over runs: the same numbers as over all runs at once, whatever the batch split.
    ``write``: also ``runs.parquet`` and ``envelopes.parquet`` in ``out``.
    """
    per_run = {k: [] for k in ("run", "trms", "final_radial", "max_radial")}
    keep = {k: [] for k in SERIES + ("lat", "lon", "align_phi")}
    curve = None
    first = None
    for path, ids in selected:  # memory-mapped, a run at a time where it is large
        n_b = len(ids)
        first = first or {k: np.array(storage.mapped(path, k)) for k in storage.SHARED}
        for k in per_run:
            per_run[k].append(np.array(storage.mapped(path, k)[:n_b]))
        room = min(n_b, shown - sum(len(x) for x in keep["north"]))
        if room > 0:
            for k in keep:
                keep[k].append(np.array(storage.mapped(path, k)[:room]))
        north, east = storage.mapped(path, "north"), storage.mapped(path, "east")
        for i in range(n_b):  # in run order: the same sum whatever the split
            c = metrics.trms_curve(north[i], east[i]) ** 2
            curve = c if curve is None else curve + c
        del north, east
    if first is None:
        raise OutputError(f"{out}: no finished runs to summarise")
    runs_df = pd.DataFrame({"run": np.concatenate(per_run["run"]),
                            "trms_m": np.concatenate(per_run["trms"]),
                            "final_radial_m": np.concatenate(per_run["final_radial"]),
                            "max_radial_m": np.concatenate(per_run["max_radial"])})
    runs_df["trms_nmi"] = runs_df["trms_m"] / u.NMI
    n = len(runs_df)
    env_df = pd.concat([_envelope(name, first["t"], selected, n, sc.analysis.percentiles)
                        for name in SERIES], ignore_index=True)
    ms = runs_df["trms_m"].to_numpy() ** 2
    trms = float(np.sqrt(ms.mean()))
    se = float(0.5 * trms * ms.std(ddof=1) / ms.mean() / np.sqrt(len(ms))) if len(ms) > 1 else np.nan
    res = MonteCarloResult(runs=runs_df, envelopes=env_df, trms_m=trms, trms_stderr_m=se,
                           t=first["t"], truth_lat=first["truth_lat"], truth_lon=first["truth_lon"],
                           align_t=first["align_t"],
                           shown={k: np.concatenate(v) for k, v in keep.items()},
                           trms_curve_ms=curve / n)
    if write:
        storage.write_atomic(out / "runs.parquet", lambda p: runs_df.to_parquet(p, index=False))
        storage.write_atomic(out / "envelopes.parquet", lambda p: env_df.to_parquet(p, index=False))
    return res


def _envelope(name, t, selected, n, pct):
    """Envelope rows of one series: mean, std (ddof 1), RMS and percentiles over the runs."""
    epochs = len(t)
    step = max(1, storage.CHUNK_BYTES // (8 * n))
    cols = {"mean": [], "std": [], "rms": []} | {f"p{p:g}": [] for p in pct}
    for a in range(0, epochs, step):
        b = min(epochs, a + step)
        x = np.empty((n, b - a))
        r = 0
        for path, ids in selected:
            m = storage.mapped(path, name)
            x[r:r + len(ids)] = m[:len(ids), a:b]
            r += len(ids)
            del m  # unmapped: the pages it touched leave this process
        cols["mean"].append(x.mean(axis=0))
        cols["std"].append(x.std(axis=0, ddof=1) if n > 1 else np.zeros(b - a))
        cols["rms"].append(np.sqrt(np.mean(np.square(x), axis=0)))
        for p, v in zip(pct, np.percentile(x, pct, axis=0)):
            cols[f"p{p:g}"].append(v)
    env = {"t_h": t / 3600.0, "series": name}
    env.update({k: np.concatenate(v) for k, v in cols.items()})
    return pd.DataFrame(env)
