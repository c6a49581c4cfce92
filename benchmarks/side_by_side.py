"""Benchmarks of two commits side by side, in one run: each script of each tree in turn.

    python benchmarks/side_by_side.py --old REF [--new DIR] [--repeat 2] [--only bench_run ...]
        [-- SCRIPT ARGS...]

The old commit is checked out into a temporary git worktree (``--new``: this working tree
by default); every benchmark script runs as that tree's own script, with that tree on
PYTHONPATH and its own numba cache, alternating old and new ``--repeat`` times so that
machine drift falls on both.  Each script's last line is its JSON figures; per figure the
best of the repeats is kept (the smallest time, the largest rate) and the table prints new
against old.  Baseline: the old commit, measured in the same run.  A figure whose name ends
in ``_s`` is a time (smaller is better), in ``per_s`` a rate (larger is better); others
(TRMS, sizes) are printed as they are.
"""

import argparse
import json
import os
from pathlib import Path
import subprocess
import sys
import tempfile

ROOT = Path(__file__).resolve().parent.parent
DEFAULT = ["bench_strapdown", "bench_pipeline", "bench_covariance", "bench_run", "bench_recording",
           "bench_memory"]


def run_script(tree, name, args, cache):
    env = dict(os.environ, PYTHONPATH=str(tree), NUMBA_CACHE_DIR=str(cache))
    p = subprocess.run([sys.executable, str(tree / "benchmarks" / f"{name}.py"), *args], env=env,
                       capture_output=True, text=True, cwd=tree)
    if p.returncode:
        raise SystemExit(f"{tree.name}/{name} failed:\n{p.stderr[-2000:]}")
    return json.loads(p.stdout.strip().splitlines()[-1])


def best(a, b, key):
    if a is None:
        return b
    if key.endswith("per_s"):
        return max(a, b)
    if key.endswith("_s"):
        return min(a, b)
    return b


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--old", required=True, help="the commit to compare against")
    ap.add_argument("--new", default=str(ROOT), help="the tree measured against it")
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--only", nargs="*", default=DEFAULT)
    ap.add_argument("script_args", nargs=argparse.REMAINDER)
    args = ap.parse_args()
    extra = [a for a in args.script_args if a != "--"]
    tmp = Path(tempfile.mkdtemp(prefix="insbench-side-"))
    old = tmp / "old"
    subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(old), args.old],
                   check=True, capture_output=True)
    trees = {"old": old, "new": Path(args.new).resolve()}
    out = {}
    try:
        for name in args.only:
            figs = {"old": {}, "new": {}}
            for _ in range(args.repeat):
                for which, tree in trees.items():
                    res = run_script(tree, name, extra, tmp / f"numba-{which}")
                    for k, v in res.items():
                        if isinstance(v, (int, float)) and not isinstance(v, bool):
                            figs[which][k] = best(figs[which].get(k), v, k)
            print(f"{name}:")
            for k in figs["new"]:
                o, n = figs["old"].get(k), figs["new"][k]
                if o is None:
                    continue
                ratio = f"{n / o:6.3f}" if o else "   -  "
                print(f"  {k:32s} old {o:12.5g}   new {n:12.5g}   new/old {ratio}")
            out[name] = figs
            sys.stdout.flush()
    finally:
        subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(old)],
                       capture_output=True)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
