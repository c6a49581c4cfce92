"""Compare two outputs of tools/identity/run.sh exactly: parquet frames, summary TRMS, scenario and run identities, table4.csv, the covariance JSON."""
import json, sys
from pathlib import Path
import pandas as pd
a, b = Path(sys.argv[1]), Path(sys.argv[2])
bad = 0
for s in ("row5", "row1", "sea", "fog", "gnss", "dvl", "ekf"):
    for f in ("runs.parquet", "envelopes.parquet"):
        x, y = pd.read_parquet(a / s / f), pd.read_parquet(b / s / f)
        try:
            pd.testing.assert_frame_equal(x, y, check_exact=True)
        except AssertionError as e:
            bad += 1; print("DIFF", s, f, str(e)[:300])
    for f in ("scenario.sha256", "run_identity.sha256"):
        if (a / s / f).read_text() != (b / s / f).read_text():
            bad += 1; print("DIFF", s, f)
    sa, sb = (json.loads((d / s / "summary.json").read_text()) for d in (a, b))
    if sa["trms_nmi"] != sb["trms_nmi"]:
        bad += 1; print("DIFF", s, "summary", sa["trms_nmi"], sb["trms_nmi"])
x, y = pd.read_csv(a / "rep/table4.csv"), pd.read_csv(b / "rep/table4.csv")
try:
    pd.testing.assert_frame_equal(x, y, check_exact=True)
except AssertionError as e:
    bad += 1; print("DIFF table4.csv", str(e)[:300])
ca, cb = (json.loads((d / "cov.json").read_text().strip().splitlines()[-1]) for d in (a, b))
ca.pop("wall_s", None); cb.pop("wall_s", None)
if ca != cb:
    bad += 1; print("DIFF cov", ca, cb)
print("IDENTICAL" if not bad else f"{bad} differences")
