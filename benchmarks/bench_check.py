"""The consistency checker's cost against the study it judges, timed.

    python benchmarks/bench_check.py [--runs 64]

``study_s``: ``scenarios/aided/check_gnss_outage.yaml``'s Monte-Carlo (``--runs`` runs on the
machine's cores, no recording) into a fresh folder; ``check_s``: the verdict's tests from
that folder's batch files (``studies.check.from_results_dir``), best of 5; baseline in the
same run: ``summarise_s``, the study's own summary of the same files (envelopes, per-run
scalars), best of 5.  ``check_overhead`` = check_s / study_s (target < 0.01).
"""

from pathlib import Path
import sys
import tempfile

from _common import emit, timed

from insbench import scenario  # noqa: E402
from insbench.runs import storage, summary  # noqa: E402
from insbench.studies import check, study  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent


def best(f, n=5):
    return min(timed(f)[1] for _ in range(n))


def main():
    import argparse
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=64)
    args = ap.parse_args()
    sc = scenario.load(ROOT / "scenarios/aided/check_gnss_outage.yaml").with_analysis(runs=args.runs)
    with tempfile.TemporaryDirectory() as d:
        out = Path(d) / "study"
        _, t_study = timed(study.run_scenario, sc, out, progress=False, recording=False)
        t_check = best(lambda: check.from_results_dir(sc, out, 0.01))
        selected = storage.select(storage.scan(out, sc.run_identity()), sc.analysis.runs)[0]
        t_sum = best(lambda: summary.summarise(sc, out, selected, sc.run_identity()))
    fig = dict(runs=args.runs, study_s=round(t_study, 2), check_s=round(t_check, 4),
               summarise_s=round(t_sum, 4), check_overhead=round(t_check / t_study, 5))
    print(f"check_gnss_outage, {args.runs} runs: study {t_study:.2f} s, checker {t_check * 1e3:.1f} ms "
          f"({100 * t_check / t_study:.2f} %), the study's own summary {t_sum * 1e3:.1f} ms")
    emit(fig)


if __name__ == "__main__":
    sys.exit(main())
