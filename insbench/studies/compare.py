"""Several filters on the same runs of one scenario: a study per filter and a table of them.

Each filter runs the scenario as its own study (``study.run_scenario`` into
``out/<label>``) with the scenario's seed, so every filter sees bit-identical IMU and aid
data run by run (``seeding``); only ``filter.type`` differs.  The table gives, per filter,
the attitude errors at the end of the fine alignment (Monte-Carlo RMS over runs, from the
stored alignment histories), the horizontal position error at the end of navigation
(Monte-Carlo RMS, the filter's own sigma, the linear ES-KF's covariance prediction), the
TRMS, and the wall time of the study.
"""

import json
from pathlib import Path
import time

import numpy as np

from insbench import units as u
from insbench.atomic import write_atomic
from insbench.estimation.errormodel import PHID, PHIE, PHIN
from insbench.runs import storage
from insbench.runs.filter_choice import factory
from insbench.scenario import Scenario
from insbench.scenario.schema import FilterSection
from insbench.studies import study


def label(name):
    """A directory name for a filter name: the built-in name, or the class's."""
    return name if ":" not in name else name.rpartition(":")[2]


def labels(names):
    """{name: directory name} for the filters of one comparison, each its own: ``label``, and
    where two share it (two files' classes of one name) the module's or file's stem before
    it, then a number (they would have written one folder, the second run resuming the
    first's runs as its own)."""
    base = {n: label(n) for n in names}
    out = dict(base)
    for n in names:
        if list(base.values()).count(base[n]) > 1 and ":" in n:
            where, _, cls = n.rpartition(":")
            stem = Path(where).stem if where.endswith(".py") else where.rpartition(".")[2]
            out[n] = f"{stem}_{cls}"
    seen = {}
    for n in names:
        k = seen[out[n]] = seen.get(out[n], 0) + 1
        if k > 1:
            out[n] = f"{out[n]}_{k}"
    return out


def out_dir(sc: Scenario, given=None):
    """Where a comparison's studies go: ``given``, else results/<name>_compare."""
    return given or f"results/{sc.name}_compare"


#: times into the fine alignment [s] at which the heading error is tabulated (and its end)
EARLY_S = (60.0, 300.0)


def _alignment_errors(sc, out):
    """Over the study's runs, from the stored alignment histories: the heading RMS [rad] at
    ``EARLY_S`` into the fine alignment, and (tilt RMS, heading RMS) [rad] at its end."""
    ident = sc.run_identity()
    found = storage.select(storage.scan(out, ident), sc.analysis.runs)[0]
    phi = np.concatenate([np.array(storage.mapped(path, "align_phi")[:len(ids)])
                          for path, ids in found])
    t = np.array(storage.mapped(found[0][0], "align_t")) - sc.alignment.coarse_s
    early = [float(np.sqrt(np.mean(phi[:, int(np.argmin(np.abs(t - s))), 2] ** 2))) for s in EARLY_S]
    end = phi[:, -1]
    return early, float(np.sqrt(np.mean(end[:, :2] ** 2))), float(np.sqrt(np.mean(end[:, 2] ** 2)))


def compare(sc: Scenario, filter_names, out, workers=None, cluster="processes", progress=True,
            force=False, recording=True):
    """Run ``sc`` once per filter name and tabulate (module docstring); returns the table as
    a dict and writes ``out/compare.json`` and ``out/compare.md``."""
    out = Path(out)
    for name in filter_names:
        factory(name)  # every name resolves before any work
    _, _, seq = study.covariance_trms(sc)  # the linear filter's prediction, the same for all
    P_end = seq.P_end
    predicted = {"alignment_tilt_sigma_deg": float(np.sqrt(0.5 * (P_end[PHIN, PHIN] + P_end[PHIE, PHIE])))
                 / u.DEG, "alignment_heading_sigma_deg": float(np.sqrt(P_end[PHID, PHID])) / u.DEG}
    rows, dirs = [], labels(filter_names)
    for name in filter_names:
        section = FilterSection(**{**(sc.filter.model_dump() if sc.filter else {}), "type": name})
        sc_f = sc.model_copy(update={"filter": section})
        o = out / dirs[name]
        t0 = time.perf_counter()
        s = study.run_scenario(sc_f, o, workers=workers, cluster=cluster, progress=progress,
                               force=force, recording=recording)
        seconds = time.perf_counter() - t0
        early, tilt, heading = _alignment_errors(sc_f, o)
        end = s.get("errors_at_end", {})
        pooled = {k: (float(np.sqrt(np.mean([end[q][k] ** 2 for q in ("north", "east")])))
                      if end and end["north"][k] is not None else None)
                  for k in ("monte_carlo_rms_m", "filter_sigma_m", "covariance_sigma_m")}
        rows.append({"filter": name, "results": str(o), "runs": s["runs"],
                     **{f"heading_rms_deg_at_{int(t)}s": h / u.DEG for t, h in zip(EARLY_S, early)},
                     "alignment_tilt_rms_deg": tilt / u.DEG,
                     "alignment_heading_rms_deg": heading / u.DEG,
                     "horizontal_rms_m": pooled["monte_carlo_rms_m"],
                     "horizontal_filter_sigma_m": pooled["filter_sigma_m"],
                     "horizontal_covariance_sigma_m": pooled["covariance_sigma_m"],
                     "trms_m": None if s["trms_nmi"]["monte_carlo"] is None
                     else s["trms_nmi"]["monte_carlo"] * u.NMI,
                     "seconds": seconds})
    table = {"scenario": sc.name, "heading_offset_deg": sc.alignment.heading_offset_deg,
             "covariance": predicted, "filters": rows}
    write_atomic(out / "compare.json", lambda p: Path(p).write_text(json.dumps(table, indent=1) + "\n"))
    write_atomic(out / "compare.md", lambda p: Path(p).write_text(markdown(table)))
    return table


def markdown(table):
    """The comparison as a Markdown table (``outputs.reports.compare_markdown``)."""
    from insbench.outputs import reports
    return reports.compare_markdown(table, EARLY_S)
