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
