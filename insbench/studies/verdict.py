"""A study's verdict: what a reviewer reads first, in the units a navigation engineer thinks in.

One JSON-able dict per study (``summary.json``'s "verdict", the recording's ``verdict``
panel, the last lines ``insbench run`` prints):

* who: the scenario, the filter (the fine alignment's, and the aided navigation's where
  there are aids), how it navigates, the runs and the seed;
* ``headline``: for a free-inertial study, the TRMS of the horizontal error over the
  navigation [nmi] (the paper's measure: covariance, Monte-Carlo with its standard error,
  the closed-form index where it applies); for an aided study, the horizontal position
  error [m] at the end of the navigation and at the worst epoch of each outage (the
  Monte-Carlo RMS over runs, the filter's own RMS sigma over runs and the closed-loop
  covariance's sigma at that epoch).  The horizontal RMS is sqrt(rms_N^2 + rms_E^2), which
  is exactly the RMS over runs of sqrt(north^2 + east^2); the sigmas combine the same way;
* ``check``: the consistency verdict of ``insbench check``, per phase (where one was made);
* ``notes``: causes the scenario itself declares for a filter sigma that cannot bound its
  errors (an IMU error the filter does not estimate).

An outage is an interval in which any aid is out (``check``'s phases use the same rule).
"""

import numpy as np

from insbench import units as u
from insbench.estimation import errormodel, filters
from insbench.runs import filter_choice

#: what an IMU error the filter leaves out does to its sigma (other blocks: ``_GENERIC``)
LEFT_OUT = {
    "b_a": "its tilt sigma does not bound the true tilt (an accelerometer bias b levels the "
           "platform off by b / g)",
    "b_g": "its heading and tilt sigma do not bound the drift a gyro bias leaves",
}
_GENERIC = "its sigma does not bound the errors they leave"


def outage_windows(t, availability):
    """[(first, last)] index pairs into t of each outage: the contiguous epochs at which any
    aid of ``availability`` (name -> (n,) 1.0 measuring / 0.0 out) is out; epoch 0 (the end
    of the alignment, before any update) is never one."""
    if not availability:
        return []
    out = np.zeros(len(t), dtype=bool)
    for up in availability.values():
        out |= np.asarray(up) == 0.0
    out[0] = False
    starts = np.flatnonzero(out & ~np.r_[False, out[:-1]])
    ends = np.flatnonzero(out & ~np.r_[out[1:], False])
    return [(int(a), int(b)) for a, b in zip(starts, ends)]


def horizontal(res, cres, k):
    """The horizontal position error [m] at epoch k of the Monte-Carlo ``res``
    (``summary.MonteCarloResult``): {"monte_carlo_rms_m", "filter_sigma_m",
    "covariance_sigma_m"} (the covariance's interpolated to ``res.t[k]``; None where absent)."""
    series = set(res.envelopes["series"])

    def rss(name):
        return float(np.hypot(res.envelope(f"{name}north", "rms")[k], res.envelope(f"{name}east", "rms")[k]))
    cov = None
    if cres is not None:
        t_c = cres.t - cres.t[0]
        cov = float(np.hypot(np.interp(res.t[k], t_c, cres.sigma["north"]),
                             np.interp(res.t[k], t_c, cres.sigma["east"])))
    return {"monte_carlo_rms_m": rss(""),
            "filter_sigma_m": rss("sigma_") if "sigma_north" in series else None,
            "covariance_sigma_m": cov}


def headline(sc, summary, res=None, cres=None, availability=None):
    """[{"quantity", ...}] the study's headline numbers (module docstring)."""
    if sc.aiding is None or res is None:
        t = summary["trms_nmi"]
        return [{"quantity": f"TRMS of the horizontal error over {sc.navigation.duration_h:g} h",
                 "unit": "nmi", "covariance": t["covariance"], "monte_carlo": t["monte_carlo"],
                 "monte_carlo_stderr": t["monte_carlo_stderr"], "index": t["index"]}]
    rows = [{"quantity": f"horizontal error at the end ({res.t[-1] / u.HOUR:g} h)", "unit": "m",
             "t_h": float(res.t[-1] / u.HOUR), **horizontal(res, cres, len(res.t) - 1)}]
    rms = np.hypot(res.envelope("north", "rms"), res.envelope("east", "rms"))
    for i, (a, b) in enumerate(outage_windows(res.t, availability), 1):
        k = a + int(np.argmax(rms[a:b + 1]))
        rows.append({"quantity": f"horizontal error, outage {i} peak", "unit": "m",
                     "t_h": float(res.t[k] / u.HOUR),
                     "outage_h": [float(res.t[a] / u.HOUR), float(res.t[b] / u.HOUR)],
                     **horizontal(res, cres, k)})
    return rows


def notes(sc):
    """[str]: each IMU error block of the scenario (a non-zero sigma) that its filter does
    not estimate, and what that does to the filter's sigma."""
    present = [b for b, _, _ in errormodel.StateLayout.from_spec(sc.imu_spec()).blocks
               if b not in errormodel.TRUTH_ONLY_BLOCKS]
    told = set(sc.alignment.filter_states)
    return [f"the filter does not estimate {b}: {LEFT_OUT.get(b, _GENERIC)}"
            for b in present if b not in told]


def by_phase(tests):
    """[{"phase", "pass", "failed"}] of a check's tests (``consistency.verdict``'s "tests":
    dicts with "phase", "statistic", "pass"), in the order of their phases."""
    phases = {}
    for t in tests:
        p = phases.setdefault(t["phase"], {"phase": t["phase"], "pass": True, "failed": []})
        if not t["pass"]:
            p["pass"] = False
            p["failed"].append(t["statistic"])
    return list(phases.values())


def filter_description(sc):
    """The study's filter as ``summary.json``, ``run --json`` and the verdict say it:
    {"type": its name, "linearisation": where its model is evaluated, "estimate" (at its own
    INS, as a real filter) or "truth" (along the true trajectory, the linear covariance's
    reference), ``filters.linearisation``}."""
    return {"type": sc.filter_name,
            "linearisation": filters.linearisation(filter_choice.factory(sc.filter_name))}


def verdict(sc, summary, res=None, cres=None, availability=None, check=None):
    """The study's verdict dict (module docstring); check: the study's judgement where it
    was judged (``consistency.verdict``: {"pass", "alpha", "tests"}), or the "check" of a
    verdict written before ({"pass", "alpha", "phases"}: ``insbench record`` keeps it)."""
    aids = [] if sc.aiding is None else list(sc.aiding.present())
    out = {"scenario": sc.name, "filter": filter_description(sc),
           "navigation": f"aided by {', '.join(aids)}" if aids else "free inertial after the alignment",
           "runs": summary["runs"], "seed": sc.analysis.seed,
           "headline": headline(sc, summary, res, cres, availability),
           "notes": notes(sc)}
    if check is not None:  # a judgement, or a verdict's own check section read back
        out["check"] = check if "phases" in check else {
            "pass": check["pass"], "alpha": check["alpha"], "phases": by_phase(check["tests"])}
    return out
