"""Executors for the Monte-Carlo batches: local worker processes or dask.distributed.

Dead workers: a process-pool worker that dies breaks the pool (``BrokenProcessPool``); a
dask cluster is watched every second and taken as lost (:class:`ClusterLost`) when its
scheduler goes or no worker is left for ``NO_WORKER_S``.  Pool workers exit when the main
process dies (a watchdog on the parent PID).  A local dask cluster stays on loopback with
no dashboard.
"""

import contextlib
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
import multiprocessing
import os
import time

from insbench.errors import FilterFailure
from insbench.runs.storage import OutputError
from insbench.runs.worker import run_and_save, run_batch

#: a dask cluster with no worker for this long [s] is taken as lost
NO_WORKER_S = 10.0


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


#: the BLAS thread pools of a worker process: one thread each (the workers already fill the
#: cores; a BLAS pool per process spinning beside the others made an aided Monte-Carlo 1.7x
#: slower on 2 cores).  A value the user set is kept.
SINGLE_THREADED_BLAS = ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "OMP_NUM_THREADS")


class _Pool(ProcessPoolExecutor):
    """Local worker processes that exit when the main process dies (a watchdog thread on the
    parent's PID), so that a SIGKILL leaves no orphans, each with single-threaded BLAS
    (``SINGLE_THREADED_BLAS``, set in the environment they are spawned with)."""

    def __init__(self, workers):
        for name in SINGLE_THREADED_BLAS:
            os.environ.setdefault(name, "1")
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


def make_executor(kind, workers):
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


def pool_execute(ex, tasks, finish):
    futures = {ex.submit(run_and_save, job.text, ids, str(job.out), job.ident): (job, ids)
               for job, ids in tasks}
    pending = set(futures)
    while pending:
        done, pending = wait(pending, return_when=FIRST_COMPLETED)
        for f in done:
            _result(f, futures[f][0])  # raises what the worker raised
            finish(*futures.pop(f))


@contextlib.contextmanager
def of_job(job):
    """A filter's failure in the block told which job's folder it is of (``FilterFailure.out``:
    ``montecarlo`` writes its traceback there)."""
    try:
        yield
    except FilterFailure as e:
        e.out = str(job.out)
        raise


def _result(future, job):
    """The future's result (raising what the worker raised, ``of_job``)."""
    with of_job(job):
        return future.result()


class ClusterLost(Exception):
    pass


def dask_execute(client, tasks, finish):
    """Map the batches, save each as it finishes, and watch the cluster: a scheduler that
    goes away, or no worker for ``NO_WORKER_S`` seconds (a worker killed with its nanny),
    stops the run (``ClusterLost``)."""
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
                    raise ClusterLost(f"no dask worker for {NO_WORKER_S:g} s") from None
                continue
            for f in done:
                job, ids = index.pop(f)
                finish(job, ids, _result(f, job))
    except lost as e:  # the scheduler or its workers went away
        raise ClusterLost(type(e).__name__) from None


def close(ex, cluster, ok=True):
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
