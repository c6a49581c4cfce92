"""The Monte-Carlo summarised from its batch files, in memory that does not grow with the runs.

``runs.parquet`` (per run: TRMS, final and maximum radial error), ``envelopes.parquet``
(per epoch and series: mean, std, RMS and the scenario's percentiles, in the series' SI
``unit``: m, mps, rad or 1; ``t_h`` from the end of the alignment), ``series.parquet``
(``export``: every run's histories, the unit in each column name), and the
:class:`MonteCarloResult` a recording or a report draws.
"""

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from insbench import units as u
from insbench.atomic import write_atomic
from insbench.analysis import metrics
from insbench.runs import storage
from insbench.runs.storage import OutputError
from insbench.runs.worker import aid_rows, aided_series, series_unit, SERIES
from insbench.scenario import Scenario


@dataclass
class MonteCarloResult:
    """A Monte-Carlo summarised.  Histories are decimated, at ``t`` [s from the end of the
    alignment]; ``shown`` holds the first runs' histories (series, lat, lon, align_phi)."""
    runs: pd.DataFrame  # per run
    envelopes: pd.DataFrame  # per epoch and series
    trms_m: float  # ensemble TRMS
    trms_stderr_m: float
    t: np.ndarray
    truth_lat: np.ndarray
    truth_lon: np.ndarray
    align_t: np.ndarray
    shown: dict
    trms_curve_ms: np.ndarray  # ensemble mean of each run's squared TRMS curve, per epoch
    histograms: dict = None  # NIS series -> its histogram over runs and epochs (``nis_histograms``)

    @property
    def n(self):
        return len(self.runs)

    @property
    def run_ids(self):
        return [int(i) for i in self.runs["run"]]

    def envelope(self, series, column):
        """One envelope column of one series, per epoch."""
        e = self.envelopes
        return e.loc[e["series"] == series, column].to_numpy()


#: the runs whose histories a summary keeps to be drawn: every run of a study of fewer than
#: ``FEW_RUNS`` (a reviewer sees the runs themselves: no percentiles are drawn of so few,
#: ``outputs.recording``), else the first ``SHOWN``
SHOWN, FEW_RUNS = 5, 10


def shown_runs(n):
    """How many of n runs a summary keeps to be drawn (``SHOWN``, ``FEW_RUNS``)."""
    return n if n < FEW_RUNS else SHOWN


def summarise(sc: Scenario, out: Path, selected, ident, write=False, shown=None):
    """Per-run summaries, per-epoch envelopes and what a recording or report draws, from the
    selected batch files (``storage.select``), in memory that does not grow with the runs.

    Pass 1 reads the batch files memory-mapped, a run at a time: per-run scalars, the
    first ``shown`` runs' histories, the ensemble TRMS curve (summed in run order).  Pass 2
    reads each series in epoch chunks of every file, memory-mapped (``storage.CHUNK_BYTES``
    for all runs at once), for the mean, the standard deviation and the exact percentiles
    over runs: the same numbers as over all runs at once, whatever the batch split.
    ``write``: also ``runs.parquet`` and ``envelopes.parquet`` in ``out``; ``shown``: the
    runs kept to be drawn (default ``shown_runs``).
    """
    if shown is None:
        shown = shown_runs(sum(len(ids) for _, ids in selected))
    per_run = {k: [] for k in ("run", "trms", "final_radial", "max_radial")}
    series = SERIES + aided_series(sc)
    keep = {k: [] for k in series + ("lat", "lon", "align_phi")}
    curve = None
    first = None
    for path, ids in selected:  # memory-mapped, a run at a time where it is large
        n_b = len(ids)
        first = first or {k: np.array(storage.mapped(path, k)) for k in storage.SHARED}
        for k in per_run:
            per_run[k].append(np.array(storage.mapped(path, k)[:n_b]))
        room = min(n_b, shown - sum(len(x) for x in keep["north"]))
        if room > 0:
            for k in keep:
                keep[k].append(np.array(storage.mapped(path, k)[:room]))
        north, east = storage.mapped(path, "north"), storage.mapped(path, "east")
        for i in range(n_b):  # in run order: the same sum whatever the split
            c = metrics.trms_curve(north[i], east[i]) ** 2
            curve = c if curve is None else curve + c
        del north, east
    if first is None:
        raise OutputError(f"{out}: no finished runs to summarise")
    runs_df = pd.DataFrame({"run": np.concatenate(per_run["run"]),
                            "trms_m": np.concatenate(per_run["trms"]),
                            "final_radial_m": np.concatenate(per_run["final_radial"]),
                            "max_radial_m": np.concatenate(per_run["max_radial"])})
    runs_df["trms_nmi"] = runs_df["trms_m"] / u.NMI
    n = len(runs_df)
    env_df = pd.concat([_envelope(name, first["t"], selected, n, sc.analysis.percentiles)
                        for name in series], ignore_index=True)
    ms = runs_df["trms_m"].to_numpy() ** 2
    trms = float(np.sqrt(ms.mean()))
    se = float(0.5 * trms * ms.std(ddof=1) / ms.mean() / np.sqrt(len(ms))) if len(ms) > 1 else np.nan
    res = MonteCarloResult(runs=runs_df, envelopes=env_df, trms_m=trms, trms_stderr_m=se,
                           t=first["t"], truth_lat=first["truth_lat"], truth_lon=first["truth_lon"],
                           align_t=first["align_t"],
                           shown={k: np.concatenate(v) for k, v in keep.items()},
                           trms_curve_ms=curve / n, histograms=nis_histograms(sc, selected))
    if write:
        write_atomic(out / "runs.parquet", lambda p: runs_df.to_parquet(p, index=False))
        write_atomic(out / "envelopes.parquet", lambda p: env_df.to_parquet(p, index=False))
    return res


#: bins of a NIS histogram over [0, dof + ``NIS_REACH`` standard deviations of chi2(dof)]
NIS_BINS, NIS_REACH = 20, 6.0


def nis_histograms(sc: Scenario, selected):
    """{``nis_<aid>``: (edges (NIS_BINS + 1,), counts (NIS_BINS,), beyond, dof)}: every run's
    NIS at every record where the aid measured (NaN elsewhere, not counted), counted in equal
    bins over [0, dof + NIS_REACH sqrt(2 dof)] (chi2(dof) has mean dof and variance 2 dof);
    ``beyond``: the count past the last edge.  Read a batch file at a time; {} unaided."""
    if sc.aiding is None:
        return {}
    out = {}
    for name in sc.aiding.present():
        dof = aid_rows(name)
        edges = np.linspace(0.0, dof + NIS_REACH * np.sqrt(2.0 * dof), NIS_BINS + 1)
        counts, beyond = np.zeros(NIS_BINS, dtype=np.int64), 0
        for path, ids in selected:
            x = np.asarray(storage.mapped(path, f"nis_{name}")[:len(ids)], dtype=float).ravel()
            x = x[np.isfinite(x)]
            counts += np.histogram(x, edges)[0]
            beyond += int(np.count_nonzero(x > edges[-1]))
        out[f"nis_{name}"] = (edges, counts, beyond, dof)
    return out


def _envelope(name, t, selected, n, pct):
    """Envelope rows of one series: mean, std (ddof 1), RMS and percentiles over the runs."""
    epochs = len(t)
    step = max(1, storage.CHUNK_BYTES // (8 * n))
    cols = {"mean": [], "std": [], "rms": []} | {f"p{p:g}": [] for p in pct}
    for a in range(0, epochs, step):
        b = min(epochs, a + step)
        x = np.empty((n, b - a))
        r = 0
        for path, ids in selected:
            m = storage.mapped(path, name)
            x[r:r + len(ids)] = m[:len(ids), a:b]
            r += len(ids)
            del m  # unmapped: the pages it touched leave this process
        cols["mean"].append(x.mean(axis=0))
        cols["std"].append(x.std(axis=0, ddof=1) if n > 1 else np.zeros(b - a))
        cols["rms"].append(np.sqrt(np.mean(np.square(x), axis=0)))
        for p, v in zip(pct, np.percentile(x, pct, axis=0)):
            cols[f"p{p:g}"].append(v)
    env = {"t_h": t / 3600.0, "series": name, "unit": series_unit(name) or "1"}
    env.update({k: np.concatenate(v) for k, v in cols.items()})
    return pd.DataFrame(env)


def export(out: Path, dest=None):
    """Every run's histories of a results folder as one parquet table, ``series.parquet``:
    a row per run and epoch, ``run``, ``t_h`` (hours from the end of the alignment, as
    ``envelopes.parquet``), then a column per stored series with its SI unit in the name
    (``north_m``, ``v_N_mps``, ``phi_N_rad``; NEES and NIS without: ``nees_navigation``);
    the units also in the file's metadata (``units``: column -> unit).  Read from the batch
    files a batch at a time.  Returns (path, runs, epochs)."""
    import json
    import pyarrow as pa
    import pyarrow.parquet as pq
    out = Path(out)
    sc = storage.load_scenario(out)
    selected = storage.complete(out, sc, *storage.select(storage.scan(out, sc.run_identity()),
                                                         sc.analysis.runs))
    dest = Path(dest) if dest is not None else out / "series.parquet"
    if dest.is_dir():
        raise OutputError(f"--out {dest}: is a folder; expected the file to write (.parquet)")
    if not dest.parent.is_dir():
        raise OutputError(f"--out {dest}: no folder {dest.parent} to write it in")
    series = SERIES + aided_series(sc)
    columns = [f"{n}_{series_unit(n)}" if series_unit(n) else n for n in series]
    units = {"run": "", "t_h": "h"} | {c: series_unit(n) or "1" for n, c in zip(series, columns)}
    meta = {"units": json.dumps(units), "t_h": "hours from the end of the alignment",
            "scenario": sc.name, "sha256": sc.sha256()}
    shape = {}

    def write(tmp):
        writer = None
        try:
            for path, ids in selected:
                t = np.asarray(storage.mapped(path, "t"))
                n_b = len(ids)
                data = {"run": np.repeat(np.asarray(ids, dtype=np.int64), len(t)),
                        "t_h": np.tile(t / u.HOUR, n_b)}
                for name, col in zip(series, columns):
                    data[col] = np.asarray(storage.mapped(path, name)[:n_b], dtype=float).reshape(-1)
                table = pa.table(data).replace_schema_metadata(meta)
                writer = writer or pq.ParquetWriter(tmp, table.schema)
                writer.write_table(table)
                shape["runs"], shape["epochs"] = shape.get("runs", 0) + n_b, len(t)
        finally:
            if writer is not None:
                writer.close()
    write_atomic(dest, write)
    return dest, shape["runs"], shape["epochs"]
