"""How a scenario's TRMS moves: with each source group scaled, with latitude, with duration.

* Sensitivity (``sensitivity``): the TRMS over [0, T] with one source group's sigmas scaled
  by k (0.1 .. 10) and everything else as the scenario gives it, from the budget
  (``studies.budget``): TRMS^2(k) = TRMS^2 - c_g + k^2 c_g, c_g the group's share.  **Choice:**
  the filter keeps the model the scenario tells it (a sensor better or worse than its
  data sheet); a filter retuned to the scaled sensor changes the gains by a second-order
  amount, which ``insbench spec`` (that reruns the covariance) accounts for.
* Latitude (``latitude_scan``): the scenario's covariance TRMS at each latitude, a set of
  covariance runs in parallel worker processes.
* Duration (``duration_curves``): the TRMS over [0, T] and the 1-sigma errors at T for every
  T up to the navigation's end (the paper's Fig 5 for any scenario), from one covariance run.
"""

import os
from concurrent.futures import ProcessPoolExecutor
import multiprocessing

import numpy as np

from insbench import units as u
from insbench.scenario import Scenario

#: the sensitivity's scale factors on a source group's sigmas
SCALES = np.logspace(-1.0, 1.0, 41)


def sensitivity(doc, scales=SCALES):
    """{group: (len(scales),) TRMS [nmi]} from a budget document (``studies.budget.document``):
    the groups are its sources' keys (the axes of an error term together)."""
    total = doc["total_trms_nmi"] ** 2
    share = {}
    for s in doc["sources"]:
        share[s["key"]] = share.get(s["key"], 0.0) + s["trms2_nmi2"]
    k2 = np.square(np.asarray(scales))
    return {key: np.sqrt(total - c + k2 * c)
            for key, c in sorted(share.items(), key=lambda kv: -kv[1])}


def _trms_at(args):
    sc, hours = args
    from insbench.studies.study import covariance_trms
    _, cres, _ = covariance_trms(sc)
    k = int(round(hours * u.HOUR / (cres.t[1] - cres.t[0])))
    return float(cres.trms_curve[k] / u.NMI)


def with_latitude(sc: Scenario, lat_deg):
    """The scenario at another latitude (its name says which)."""
    return sc.model_copy(update={"site": sc.site.model_copy(update={"lat_deg": float(lat_deg)}),
                                 "name": f"{sc.name}_lat{lat_deg:g}"})


def latitude_scan(sc: Scenario, lats_deg, hours, workers=None):
    """(len(lats),) TRMS [nmi] over the first ``hours`` of navigation at each latitude [deg],
    one covariance run each, on ``workers`` processes (default: the cores)."""
    jobs = [(with_latitude(sc, lat), hours) for lat in lats_deg]
    workers = max(1, min(workers or os.cpu_count() or 1, len(jobs)))
    if workers == 1:
        return np.array([_trms_at(j) for j in jobs])
    with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn")) as pool:
        return np.array(list(pool.map(_trms_at, jobs)))


def duration_curves(cres):
    """(t_h, {name: (N+1,) [nmi]}) of a covariance result of the navigation phase: the TRMS
    over [0, T] and the 1-sigma north, east and RMS radial errors at T, against T [h]."""
    s = cres.sigma
    return ((cres.t - cres.t[0]) / u.HOUR,
            {"TRMS over [0, T]": cres.trms_curve / u.NMI, "1 sigma north": s["north"] / u.NMI,
             "1 sigma east": s["east"] / u.NMI, "RMS radial": s["radial"] / u.NMI})


def out_dir(sc: Scenario, given=None):
    """Where a scenario's scans go: ``given``, else results/<name>/scan."""
    from pathlib import Path
    return Path(given or f"results/{sc.name}/scan")


def run(sc: Scenario, doc, lats_deg, workers, out):
    """The three scans of ``sc`` at the budget document's T, their figures and scan.json in
    ``out``; returns the JSON-able document."""
    import json
    from insbench.outputs import figures
    from insbench.atomic import write_atomic
    from insbench.studies.study import covariance_trms
    hours = doc["hours"]
    curves = sensitivity(doc)
    lat_trms = latitude_scan(sc, lats_deg, hours, workers)
    _, cres, _ = covariance_trms(sc)
    t_h, dur = duration_curves(cres)
    out.mkdir(parents=True, exist_ok=True)
    figures.sensitivity_figure(out / "sensitivity.png", f"{sc.name}: TRMS over [0, {hours:g} h] with "
                               f"one source group scaled", SCALES, curves, doc["total_trms_nmi"])
    figures.latitude_figure(out / "latitude.png", f"{sc.name}: TRMS over [0, {hours:g} h] against "
                            f"latitude (its alignment filter at each)", lats_deg, lat_trms,
                            sc.site.lat_deg)
    figures.duration_figure(out / "duration.png", f"{sc.name}: errors against the time after the "
                            f"alignment (covariance, its alignment filter)", t_h, dur)
    res = {"scenario": sc.name, "hours": hours, "total_trms_nmi": doc["total_trms_nmi"],
           "sensitivity": {"scales": SCALES.tolist(), "trms_nmi": {k: v.tolist() for k, v in curves.items()}},
           "latitude": {"lat_deg": list(lats_deg), "trms_nmi": lat_trms.tolist()},
           "duration": {"hours": t_h.tolist(), **{k: v.tolist() for k, v in dur.items()}}}
    write_atomic(out / "scan.json", lambda p: p.write_text(json.dumps(res)))
    return res
