"""`insbench table4 --runs N`: the whole Table 4 reproduction, timed.

    python benchmarks/bench_table4.py [--runs 100] [--reports reports]

Seven rows x two error sets, each: covariance through the alignment, and N nonlinear
runs (1 h alignment + 24 h at 100 Hz) on the local worker processes.  Prints wall time,
IMU samples/s over all runs, peak memory (this process and the largest worker), and
the table; JSON line last.  Baseline measured in the same run: the covariance-only
table (``--runs 0``).
"""

import argparse
import resource
import tempfile
import time

from _common import emit

from insbench.studies import table4  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=100)
    ap.add_argument("--reports", default=None, help="write table4.md/.csv here (default: a temp dir)")
    args = ap.parse_args()
    reports = args.reports or tempfile.mkdtemp(prefix="insbench-table4-")
    t0 = time.perf_counter()
    table4.table4(runs=0, out=tempfile.mkdtemp(), reports=tempfile.mkdtemp(), progress=False)
    t_cov = time.perf_counter() - t0
    t0 = time.perf_counter()
    rows = table4.table4(runs=args.runs, out=tempfile.mkdtemp(prefix="insbench-mc-"),
                        reports=reports, progress=False)
    wall = time.perf_counter() - t0
    samples = 0
    for _, sc in table4.table4_scenarios():
        samples += 2 * args.runs * (sc.alignment.duration_h + sc.navigation.duration_h) * 3600 \
            * sc.imu.rate_hz
    self_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    child_mb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024.0
    worst = max(abs(r["monte_carlo_nmi"] / r["covariance_nmi"] - 1) for r in rows) \
        if args.runs else None
    print(open(f"{reports}/table4.md").read())
    print(f"table4 --runs {args.runs}: {wall:.0f} s wall, {samples:.3g} IMU samples "
          f"({samples / wall:.3g} samples/s), peak RSS {self_mb:.0f} MB (main), "
          f"{child_mb:.0f} MB (largest worker); covariance only: {t_cov:.1f} s")
    emit(dict(runs=args.runs, wall_s=round(wall, 1), samples=samples,
              samples_per_s=samples / wall, peak_rss_main_mb=round(self_mb, 1),
              peak_rss_worker_mb=round(child_mb, 1), covariance_only_wall_s=round(t_cov, 1),
              max_mc_vs_covariance=worst, reports=reports))


if __name__ == "__main__":
    main()
