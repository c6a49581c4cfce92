"""Monte-Carlo: a scenario's runs in batches on an executor, resumable, summarised at the end.

Seeding (``seeding``): run i's numbers depend on its index only.  Each batch is computed by
a worker (``worker.run_batch``) on an executor (``executors``: local processes or dask) and
saved at once to the results folder (``storage``: ``runs/batch_<first>_<last>.npz``, by the
local worker process that made it; dask workers, which may be on other machines, send it
back to be written) and dropped from memory; a rerun finds the finished runs whatever the
split that made them and computes only the others.  The per-run histories are kept
decimated (``outputs.decimation_s``), never at the IMU or output rate.  At the end the
batch files are summarised in bounded memory (``summary``).
"""

import contextlib
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
import os
from pathlib import Path

from insbench.atomic import write_atomic
from insbench.errors import FilterFailure, Stopped, WriteFailure
from insbench.runs import executors, storage
from insbench.runs.progress import runs as runs_progress
from insbench.runs.executors import check_scheduler
from insbench.runs.summary import MonteCarloResult, summarise
from insbench.runs.worker import run_batch
from insbench.scenario import Scenario

#: the file of a results folder that holds the traceback of the filter that broke its run
FILTER_TRACEBACK = "filter-error.txt"

__all__ = ["Job", "MonteCarloResult", "RunInterrupted", "check_scheduler", "execute",
           "finish_job", "held", "load_result", "prepare_job", "simulate"]


class RunInterrupted(Stopped, RuntimeError):
    """The batch stopped before the end (signal, dead worker, lost scheduler); what finished is
    on disk and a rerun resumes.  ``kept`` and ``total`` count runs."""

    def __init__(self, why, kept, total, out):
        super().__init__(f"{why}; {kept} of {total} runs are kept in {out}; run the same command "
                         f"again to resume")
        self.kept, self.total = kept, total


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
    bar = runs_progress(sum(len(ids) for _, ids in tasks), "Monte-Carlo", progress)

    def finish(job, ids, res=None):  # res None: the worker saved the batch itself
        if res is not None:
            storage.save_batch(job.out, res, job.ident)
        job.done.append((storage.batch_path(job.out, ids), ids))
        job.done.sort(key=lambda d: d[1][0])
        job.todo.remove(ids)
        bar.update(len(ids))
    ex = executors.make_executor(cluster, workers) if tasks else None
    ok = False
    try:
        if ex is None:
            for job, ids in tasks:
                with executors.of_job(job):
                    res = run_batch(job.text, ids, threads=workers)
                finish(job, ids, res)
                # (the batch is saved and let go before the next one is computed)
        elif cluster == "processes":
            executors.pool_execute(ex, tasks, finish)
        else:
            executors.dask_execute(ex, tasks, finish)
        ok = True
    except KeyboardInterrupt:
        raise _interrupted("interrupted", jobs) from None
    except BrokenProcessPool:
        raise _interrupted("a worker process died", jobs) from None
    except executors.ClusterLost as e:
        raise _interrupted(f"lost the dask cluster ({e})", jobs) from None
    except FilterFailure as e:
        raise _filter_failed(e, jobs) from None
    except WriteFailure as e:
        raise _unwritten(e, jobs) from None
    finally:
        bar.close()
        executors.close(ex, cluster, ok)


def _filter_failed(e, jobs):
    """A driven filter's failure (``filter_contract.FilterBroke``) as one line that says where
    its traceback is and how many runs are kept: the traceback written into the results
    folder of the scenario whose filter failed (``e.out``, set by the executor; the first
    job's where none says)."""
    out = Path(getattr(e, "out", jobs[0].out))
    where = ""
    if getattr(e, "detail", ""):
        path = out / FILTER_TRACEBACK
        try:
            write_atomic(path, lambda p: p.write_text(e.detail))
            where = f"; its traceback is in {path}"
        except WriteFailure:
            where = "; its traceback could not be written"
    kept, total, _ = _kept(jobs)
    failed = type(e)(f"{e}{where}; {kept} of {total} runs are kept in {out}; fix the filter and "
                     f"run the same command again to resume")
    failed.detail = getattr(e, "detail", "")
    return failed


def _unwritten(e, jobs, then="to resume"):
    """A file that could not be written (a full disk): one line with the runs kept and what
    the same command does ``then``."""
    kept, total, where = _kept(jobs)
    return WriteFailure(f"{e}; {kept} of {total} runs are kept in {where}; make room (or fix "
                        f"the folder) and run the same command again {then}")


def _kept(jobs):
    """(runs kept, runs in all, the folders: the first three) of ``jobs``."""
    kept = sum(j.kept() for j in jobs)
    total = sum(j.sc.analysis.runs for j in jobs)
    return kept, total, (", ".join(str(j.out) for j in jobs[:3]) + (" ..." if len(jobs) > 3 else ""))


def _interrupted(why, jobs):
    return RunInterrupted(why, *_kept(jobs))


def simulate(sc: Scenario, out: Path, workers=None, cluster="processes", batch_size=None,
             progress=True, force=False):
    """Run (or resume) the scenario's Monte-Carlo into its results folder.

    Parameters
    ----------
    sc : Scenario
    out : path
        The results folder (locked while this runs; see ``storage``).
    workers : int, optional
        Processes (default: the scenario's ``analysis.workers``, else the cores).
    cluster : str
        "processes" (local worker processes), "local" (a dask LocalCluster on 127.0.0.1,
        no dashboard) or a dask scheduler address "tcp://host:port".
    batch_size : int, optional
        Runs per batch (default: the scenario's ``batch_runs``, else runs / workers, <= 64).
    progress : bool
        The runs done: a bar on a terminal, a line per tenth of the runs elsewhere.
    force : bool
        Replace a folder that holds another scenario's runs.

    Returns
    -------
    summary.MonteCarloResult
    """
    workers = workers or sc.analysis.workers or os.cpu_count() or 1
    job = prepare_job(sc, out, workers, batch_size, force)
    try:
        execute([job], workers, cluster, progress)
        return finish_job(job)
    finally:
        job.release()


def load_result(out):
    """(Scenario, MonteCarloResult or None) of the runs in ``out``, read only; raises
    ``storage.OutputError`` (one line) unless every run of the scenario is there and sound
    (``storage.complete``): nothing is drawn from a part of the results."""
    out = Path(out)
    sc = storage.load_scenario(out)
    ident = sc.run_identity()
    selected, missing = storage.select(storage.scan(out, ident), sc.analysis.runs)
    storage.complete(out, sc, selected, missing)
    return sc, (summarise(sc, out, selected, ident) if selected else None)


def finish_job(job: Job, shown=None):
    """Summarise a finished job from its batch files and write the parquet files (a file
    that cannot be written: one line, every run kept)."""
    try:
        return summarise(job.sc, job.out, job.done, job.ident, write=True, shown=shown)
    except WriteFailure as e:
        raise _unwritten(e, [job], "(it summarises them without running them again)") from None


