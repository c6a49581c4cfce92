"""Write time and size of the recording of a 100-run, 24 h study.

    python benchmarks/bench_recording.py [--runs 100]

The covariance analysis and the alignment filter are the real ones of Table 4 row 3;
the 100 Monte-Carlo histories are the real decimated result layout (60 s, 24 h) filled
with the covariance-consistent Gaussian draws of each epoch (writing does not depend on
where the numbers came from), written as batch files and summarised as a study does; the
write time is that of the recording alone.  Baseline in the same run: logging the same position
series sample by sample with ``rr.log`` for one run.  Also runs ``rerun rrd verify``.
"""

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _common import emit

import numpy as np  # noqa: E402

from insbench import scenario  # noqa: E402
from insbench.outputs import recording  # noqa: E402
from insbench.runs import storage, summary as mc_summary  # noqa: E402
from insbench.studies import study  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent


def fake_results(sc, cres, seq, runs, per_batch=50):
    rng = np.random.default_rng(0)
    t = np.arange(0, sc.navigate_s + 1, sc.outputs.decimation_s)
    k = np.searchsorted(cres.t - cres.t[0], t)
    out = []
    for b in range(0, runs, per_batch):
        n = min(per_batch, runs - b)
        r = {"t": t, "run": np.arange(b, b + n)}
        for q in ("north", "east", "v_N", "v_E", "phi_N", "phi_E", "phi_D"):
            sig = cres.sigma[q][k]
            r[q] = rng.standard_normal((n, len(t))) * sig
        r["radial"] = np.hypot(r["north"], r["east"])
        r["lat"] = cres.t[0] * 0 + np.radians(36.0) + r["north"] / 6.37e6
        r["lon"] = np.radians(127.0) + r["east"] / 5.16e6
        r["truth_lat"], r["truth_lon"] = np.full(len(t), np.radians(36.0)), np.full(len(t), np.radians(127.0))
        r["align_t"] = seq.t[9::10]
        r["align_phi"] = rng.standard_normal((n, len(r["align_t"]), 3)) * 1e-5
        r["trms"] = np.sqrt(np.mean(r["radial"][:, 1:] ** 2, axis=1))
        r["final_radial"], r["max_radial"] = r["radial"][:, -1], r["radial"].max(axis=1)
        out.append(r)
    return out


def summarised(sc, results, d):
    """The fake batches written as batch files and summarised, as a study would."""
    ident = sc.run_identity()
    (d / "runs").mkdir(parents=True)
    for r in results:
        storage.save_batch(d, r, ident)
    selected, _ = storage.select(storage.scan(d, ident), sc.analysis.runs)
    return mc_summary.summarise(sc, d, selected, ident)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=100)
    args = ap.parse_args()
    sc = scenario.load(ROOT / "scenarios/table4/row3_turn90_every_2h.yaml").with_analysis(runs=args.runs)
    trms, cres, seq = study.covariance_trms(sc)
    results = fake_results(sc, cres, seq, args.runs)
    summary = study._summary(sc, trms, study.index_trms(sc))
    d = Path(tempfile.mkdtemp(prefix="insbench-rec-"))
    mc = summarised(sc, results, d / "out")
    t0 = time.perf_counter()
    path = recording.write(d / "r.rrd", sc, summary, mc, cres, seq, study.trms_curves(sc, cres, mc))
    wall = time.perf_counter() - t0
    size = path.stat().st_size / 1e6
    verify = subprocess.run([str(Path(sys.executable).with_name("rerun")), "rrd", "verify", str(path)],
                            capture_output=True, text=True)
    import rerun as rr
    rec = rr.RecordingStream("baseline", send_properties=False)
    rec.save(str(d / "baseline.rrd"))
    t0 = time.perf_counter()
    for i, tt in enumerate(results[0]["t"]):
        rec.set_time("sim_time", duration=float(tt))
        rec.log("errors/north", rr.Scalars([results[0]["north"][0, i]]))
    rec.flush()
    t_base = time.perf_counter() - t0
    print(f"recording of {args.runs} runs x 24 h: {wall:.2f} s, {size:.1f} MB; "
          f"rerun rrd verify: {'ok' if verify.returncode == 0 else verify.stderr.strip()}")
    print(f"baseline: rr.log per sample, one series of one run: {t_base:.2f} s "
          f"({len(results[0]['t'])} samples)")
    emit(dict(runs=args.runs, write_s=round(wall, 3), size_mb=round(size, 2),
              verify_ok=verify.returncode == 0, baseline_one_series_per_sample_s=round(t_base, 3)))


if __name__ == "__main__":
    main()
