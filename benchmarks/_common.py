"""Shared helpers for the benchmark scripts (not part of the package)."""

import json
import os
import resource
import sys
import time


def cold_numba_cache():
    """Point numba's cache at a fresh directory so compile time is measured cold."""
    import tempfile
    os.environ["NUMBA_CACHE_DIR"] = tempfile.mkdtemp(prefix="insbench-bench-numba-")


def batch_args(runs=64, hours=24.0, dt=0.01):
    """Parse --runs and --hours; return (args, number of IMU samples at dt)."""
    import argparse
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=runs)
    ap.add_argument("--hours", type=float, default=hours)
    args = ap.parse_args()
    return args, int(round(args.hours * 3600 / dt))


def timed(f, *a, **k):
    t0 = time.perf_counter()
    r = f(*a, **k)
    return r, time.perf_counter() - t0


def peak_rss_mb():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def emit(figures):
    """Print the figures as the last line: one JSON object."""
    sys.stdout.flush()
    print(json.dumps(figures))
