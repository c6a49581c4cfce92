"""The command line's start-up, timed: what a user waits for before anything happens.

    python benchmarks/bench_cli.py

Each command as a user starts it (the console script beside this interpreter), best of 5:
``insbench --help``, ``insbench --version``, ``insbench run --help``; baseline in the same run: ``python -c pass`` (the interpreter
alone).  Target: ``--help`` under 0.3 s (the heavy modules, numba and scipy, are imported
only by the commands that compute).
"""

import subprocess
import sys
import time

from _common import emit

from pathlib import Path

#: the installed command (its console-script wrapper, as a user starts it), then the baseline
INSBENCH = str(Path(sys.executable).with_name("insbench"))
CASES = {"help_s": [INSBENCH, "--help"], "version_s": [INSBENCH, "--version"],
         "run_help_s": [INSBENCH, "run", "--help"], "python_s": [sys.executable, "-c", "pass"]}


def best(args, n=5):
    times = []
    for _ in range(n):
        t0 = time.perf_counter()
        subprocess.run(args, capture_output=True, check=True)
        times.append(time.perf_counter() - t0)
    return min(times)


def main():
    fig = {name: round(best(args), 3) for name, args in CASES.items()}
    print(f"insbench --help {fig['help_s']:.3f} s, --version {fig['version_s']:.3f} s, run --help "
          f"{fig['run_help_s']:.3f} s; the interpreter alone {fig['python_s']:.3f} s (target: --help < 0.3 s)")
    emit(fig)


if __name__ == "__main__":
    sys.exit(main())
