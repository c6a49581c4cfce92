# Numbers of a source tree, for a bit-identity check between two commits.
#
#   bash tools/identity/run.sh SRC OUT     # SRC: a checkout (e.g. a git worktree of the old commit)
#   python tools/identity/compare.py OLD_OUT NEW_OUT
#
# Runs the small scenarios beside this script (row 5 all errors with position aiding, bias
# feedback and two filter blocks; row 1; the sea-state and FOG examples; GNSS-aided navigation
# through an outage and DVL-aided navigation with lock losses: the compiled aided loop; the
# same GNSS study with the total-state EKF: the driven loops; each
# shortened),
# `insbench table4 --runs 0` and `insbench covariance --alignment filter`, all through the
# CLI of SRC (so any layout of the package works), with its own numba cache.
set -e
HERE=$(cd "$(dirname "$0")" && pwd)
SRC=$(cd "$1" && pwd); OUT=$2; rm -rf "$OUT"; mkdir -p "$OUT"; OUT=$(cd "$OUT" && pwd)
export PYTHONPATH=$SRC NUMBA_CACHE_DIR=$OUT/numba
PY=${PYTHON:-python}
# From OUT, with -P: `python -c` would put the working directory first on sys.path, and run
# from a checkout it imported that checkout's insbench, not SRC's (both sides the same code).
cd "$OUT"
$PY -P -c "import insbench, sys; sys.exit(0 if insbench.__file__.startswith('$SRC/') else
          f'identity: insbench imported from {insbench.__file__}, not from $SRC')"
cli() { $PY -P -c "import sys; from insbench.cli import main; sys.argv = ['insbench'] + sys.argv[1:]; sys.exit(main())" "$@"; }
# a command that fails is said (its log) and makes the whole run fail: an identity check of
# numbers written before a crash would otherwise pass (issue 28: a table4 that crashed
# after writing table4.csv compared IDENTICAL)
failed=0
fail() { echo "FAIL $1"; tail -5 "$2"; failed=1; }
for s in row5 row1 sea fog gnss dvl ekf; do
  cli run "$HERE/$s.yaml" --out "$OUT/$s" --workers 2 --quiet > "$OUT/$s.log" 2>&1 || fail "$s" "$OUT/$s.log"
done
cli table4 --runs 0 --reports "$OUT/rep" --out "$OUT/t4res" > "$OUT/t4.log" 2>&1 || fail table4 "$OUT/t4.log"
cli covariance --motion turn90_every_2h --alignment filter --hours 6 --json > "$OUT/cov.json" 2>&1 || fail covariance "$OUT/cov.json"
exit $failed
