"""Peak memory of the main process against the number of runs: flat, not growing with them.

    python benchmarks/bench_memory.py [--runs 64 256 1024] [--rate-hz 10]

Each size is a fresh ``insbench run --no-recording`` of Table 4 row 1 (1 h alignment,
24 h navigation) with the histories kept at 1 s (``imu.output_interval_s`` and
``outputs.decimation_s`` 1 s), the main process's resident set sampled every 20 ms
(psutil; its worker processes are not counted: each holds one batch of at most 64 runs
whatever the study's size).  The IMU rate changes the compute time only, not what is
kept, so the default is 10 Hz.  Baseline in the same run: the peak of ``insbench
validate`` of the same file (the interpreter and the imports).  For comparison, the
issue measured 445, 594 and 1282 MiB for 64, 256 and 1024 runs before batches were
summarised from the files.
"""

import argparse
import os
from pathlib import Path
import subprocess
import sys
import tempfile
import threading
import time

from _common import emit

import psutil  # noqa: E402
import yaml  # noqa: E402

from insbench import scenario  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent


def peak_rss_mib(cmd, env):
    """(peak RSS of the process [MiB], wall time [s], return code)."""
    t0 = time.perf_counter()
    p = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    peak = [0]
    proc = psutil.Process(p.pid)

    def watch():
        while p.poll() is None:
            try:
                peak[0] = max(peak[0], proc.memory_info().rss)
            except psutil.Error:
                break
            time.sleep(0.02)
    w = threading.Thread(target=watch)
    w.start()
    _, err = p.communicate()
    w.join()
    if p.returncode:
        sys.stderr.write(err.decode())
    return peak[0] / 2**20, time.perf_counter() - t0, p.returncode


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, nargs="+", default=[64, 256, 1024])
    ap.add_argument("--rate-hz", type=float, default=10.0)
    args = ap.parse_args()
    d = Path(tempfile.mkdtemp(prefix="insbench-mem-"))
    base = scenario.load(ROOT / "scenarios/table4/row1_stationary.yaml")
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    cli = [sys.executable, "-m", "insbench.cli"]
    figures = {"rate_hz": args.rate_hz}
    for n in args.runs:
        sc = base.with_analysis(runs=n).model_copy(update={
            "imu": base.imu.model_copy(update={"rate_hz": args.rate_hz, "output_interval_s": 1.0}),
            "outputs": base.outputs.model_copy(update={"decimation_s": 1.0})})
        path = d / f"runs{n}.yaml"
        path.write_text(yaml.safe_dump(sc.model_dump(mode="json")))
        if n == args.runs[0]:
            mib, wall, rc = peak_rss_mib(cli + ["validate", str(path)], env)
            print(f"baseline: insbench validate: peak {mib:.0f} MiB")
            figures["baseline_validate_mib"] = round(mib, 1)
        mib, wall, rc = peak_rss_mib(cli + ["run", str(path), "--out", str(d / f"out{n}"),
                                           "--no-recording", "--quiet"], env)
        disk = sum(f.stat().st_size for f in (d / f"out{n}" / "runs").glob("*.npz")) / 2**20
        print(f"{n:5d} runs: main process peak {mib:.0f} MiB, {wall:.0f} s, batch files "
              f"{disk:.0f} MiB{'' if rc == 0 else f', exit {rc}'}")
        figures[f"peak_mib_{n}"] = round(mib, 1)
        figures[f"wall_s_{n}"] = round(wall, 1)
    peaks = [figures[f"peak_mib_{n}"] for n in args.runs]
    figures["largest_over_smallest"] = round(max(peaks) / min(peaks), 3)
    print(f"largest / smallest peak: {figures['largest_over_smallest']:.2f} (flat within 20 %: "
          f"{'yes' if figures['largest_over_smallest'] <= 1.2 else 'no'})")
    emit(figures)


if __name__ == "__main__":
    main()
