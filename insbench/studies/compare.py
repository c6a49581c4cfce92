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
    t, rms = _alignment_rms(sc, out)
    t = t - sc.alignment.coarse_s
    early = [float(rms[int(np.argmin(np.abs(t - s))), 2]) for s in EARLY_S]
    return early, float(np.sqrt(np.mean(rms[-1, :2] ** 2))), float(rms[-1, 2])


def compare(sc: Scenario, filter_names, out, workers=None, cluster="processes", progress=True,
            force=False, recording=True):
    """Run ``sc`` once per filter name and tabulate (module docstring); returns the table as
    a dict and writes ``out/compare.json`` and ``out/compare.md``."""
    out = Path(out)
    for name in filter_names:
        factory(name)  # every name resolves before any work
    _, cres, seq = study.covariance_trms(sc)  # the linear filter's prediction, the same for all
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
    if recording and sc.outputs.recording and all(r["runs"] for r in rows):
        from insbench.outputs import recording as rec
        panels, tabs = overlay_panels(sc, cres, [(r["filter"], Path(r["results"])) for r in rows])
        path = rec.write_overlay(out / "compare.rrd", f"{sc.name}-compare-{sc.sha256()[:16]}",
                                 markdown(table), panels, tabs)
        table["recording"] = str(path)
    return table


def overlay_panels(sc: Scenario, cres, studies):
    """What ``outputs.recording.write_overlay`` draws of filters on the same runs: for each
    navigation error the Monte-Carlo RMS over runs of every filter (``studies``: [(filter
    name, results folder)], in order, each a ``recording.PALETTE`` colour) beside the
    covariance's 1 sigma (blue, the linear ES-KF's, the same for all), and the filter's own
    sigma (RMS over runs, thin) where it keeps one; each filter's TRMS curve; aided, each
    filter's ANEES of the judged navigation errors; each filter's fine-alignment attitude
    error, RMS over runs.  Returns (panels, tabs)."""
    from insbench.outputs.recording import PALETTE, QUANTITIES, STYLE
    from insbench.runs import montecarlo
    from insbench.runs.worker import nees_sub_states
    t0 = sc.alignment_config().duration
    loaded = [(name, *montecarlo.load_result(o), o) for name, o in studies]
    cov_c, cov_w = STYLE["covariance"]
    nav = (0.0, sc.navigate_s)
    panels = []
    for q, unit, scale in QUANTITIES:
        series = [(f"covariance {'RMS' if q == 'radial' else '1 sigma'} [{unit}]", cov_c, cov_w,
                   cres.t - t0, cres.sigma[q] / scale)]
        for k, (name, _, mc, _) in enumerate(loaded):
            c = PALETTE[k % len(PALETTE)]
            series.append((f"{name}: RMS over {mc.n} runs [{unit}]", c, 2.0, mc.t, mc.envelope(q, "rms") / scale))
            if f"sigma_{q}" in set(mc.envelopes["series"]):
                series.append((f"{name}: the filter's own sigma, RMS over runs [{unit}]", c[:3] + [150], 1.0,
                               mc.t, mc.envelope(f"sigma_{q}", "rms") / scale))
        panels.append({"origin": f"errors/{q}", "series": series, "span": nav,
                       "title": f"{q} error [{unit}] · blue: covariance · a colour per filter (RMS over runs; "
                                f"thin: its own sigma)"})
    panels.append({"origin": "trms", "title": "TRMS over [0, t] [nmi] · a colour per filter", "span": nav,
                   "series": [(f"{name} [nmi]", PALETTE[k % len(PALETTE)], 2.0, mc.t,
                               np.sqrt(mc.trms_curve_ms) / u.NMI)
                              for k, (name, _, mc, _) in enumerate(loaded)]})
    tabs = [("TRMS", ["trms"])]
    if sc.aiding is not None:
        dof = next(len(i) for n, i in nees_sub_states() if n == "navigation")
        panels.append({"origin": "consistency/nees_navigation", "span": nav, "series": [
            (f"{name}: ANEES, mean over {mc.n} runs", PALETTE[k % len(PALETTE)], 2.0, mc.t,
             mc.envelope("nees_navigation", "mean")) for k, (name, _, mc, _) in enumerate(loaded)]
            + [(f"expected: {dof} (the dof)", *STYLE["expected"], nav, np.full(2, float(dof)))],
            "title": "ANEES of the navigation errors · a colour per filter (the dof when honest)"})
        tabs.insert(0, ("ANEES", ["consistency/nees_navigation"]))
    for i, a in enumerate("NED"):
        series = []
        for k, (name, sc_f, mc, o) in enumerate(loaded):
            t, rms = _alignment_rms(sc_f, o)
            series.append((f"{name}: phi_{a} RMS over {mc.n} runs [µrad]", PALETTE[k % len(PALETTE)], 2.0,
                           t - t0, rms[:, i] / u.URAD))
        panels.append({"origin": f"alignment/phi_{a}", "series": series, "span": (sc.alignment.coarse_s - t0, 0.0),
                       "title": f"fine alignment: phi_{a} RMS over runs [µrad] · a colour per filter"})
    tabs.append(("alignment", [f"alignment/phi_{a}" for a in "NED"]))
    tabs.append(("velocity and attitude", [f"errors/{q}" for q in ("v_N", "v_E", "phi_N", "phi_E", "phi_D")]))
    return panels, tabs


def _alignment_rms(sc, out):
    """(t [s from the start], (J, 3) RMS over the study's runs of the attitude error [rad])
    of the fine alignment, from the stored alignment histories."""
    found = storage.select(storage.scan(out, sc.run_identity()), sc.analysis.runs)[0]
    phi = np.concatenate([np.array(storage.mapped(path, "align_phi")[:len(ids)]) for path, ids in found])
    return np.array(storage.mapped(found[0][0], "align_t")), np.sqrt(np.mean(phi ** 2, axis=0))


def markdown(table):
    """The comparison as a Markdown table (``outputs.reports.compare_markdown``)."""
    from insbench.outputs import reports
    return reports.compare_markdown(table, EARLY_S)
