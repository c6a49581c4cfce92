"""A study's consistency verdict: which tests, at which epochs, on which runs.

The statistics and the false-alarm design are ``analysis.consistency``'s (each test on its
own disjoint group of runs at one epoch, Sidak over the tests: a consistent filter fails a
study with probability alpha).  This module chooses the tests of an aided study, from its
outage schedule, at the output records (t from the end of the alignment):

* "alignment": the NEES of the judged navigation errors (``errormodel.JUDGED``: horizontal
  position and velocity, attitude) at the first record, the end of the fine alignment;
* "aided": at the last record before the first outage (or the last record): that NEES,
  each aid's NIS, and each aid's whiteness (its normalised first innovation row at this
  record and the one before);
* "outage k": that NEES at the last record inside outage k (the first ``MAX_OUTAGES``);
* "recovery k": that NEES and each aid's NIS 10 min after outage k (if inside the run);
* "end": the coverage of the whitened judged errors within +-2 sigma at the last record.

Each test's runs are sized by its power (``runs_each_needs``: the fewest runs for
``consistency.POWER`` against ``consistency.ALTERNATIVE`` at its Sidak level) and shared out
by need (``consistency.sized_groups``); ``runs_for_power`` is their sum, what the command
line's check runs by default and the least it takes without ``--low-power``.

Beside the verdict, **diagnostics** locate a failure: at the same epochs, on all the runs,
the NEES of each sub-state (position, velocity, attitude, each bias block), each aid's
whiteness at lags 1 .. ``WHITENESS_LAGS``, and the coverage within +-1, 2, 3 sigma.  Each
is at level alpha on its own (no Sidak) and they share runs, so they are not part of the
verdict: a consistent filter has about alpha of them outside their bands by chance.

An outage is an interval in which any aid is out.  The errors are in metres (position),
m/s and rad; the filter's covariance is mapped to the same units at the true latitude.
"""

import zipfile
from dataclasses import dataclass

import numpy as np

from insbench.errors import UserError
from insbench import earth, units as u
from insbench.analysis import consistency
from insbench.estimation import errormodel
from insbench.runs.worker import aid_rows, bias_errors

RECOVERY_S = 600.0  #: [s] after an outage's end, the recovery test's epoch
MAX_OUTAGES = 2  #: outages judged (the first ones): each adds tests, and each test its runs
COVERAGE_SIGMA = 2.0
WHITENESS_LAGS = 3  #: the diagnostics' whiteness lags [records]
DIAGNOSTIC_SIGMAS = (1.0, 2.0, 3.0)
#: the NEES test's name: of the navigation errors alone, or with the bias states the filter has
NEES_NAME = {False: "NEES navigation", True: "NEES navigation+biases"}


def _epochs(t, available):
    """[(phase, record index)] of the module docstring's phases; available (A, m) bool (the
    first record, the end of the alignment, has no aided update: not an outage)."""
    any_out = ~np.all(available, axis=0) if len(available) else np.zeros(len(t), bool)
    any_out[0] = False
    starts = np.flatnonzero(any_out & ~np.r_[False, any_out[:-1]])
    ends = np.flatnonzero(any_out & ~np.r_[any_out[1:], False])
    out = [("alignment", 0)]
    aided = starts[0] - 1 if len(starts) else len(t) - 1
    out.append(("aided", int(aided)))
    for k, (a, b) in enumerate(list(zip(starts, ends))[:MAX_OUTAGES], 1):
        out.append((f"outage {k}", int(b)))
        later = np.flatnonzero(t >= t[b] + RECOVERY_S)
        if len(later):
            out.append((f"recovery {k}", int(later[0])))
    out.append(("end", len(t) - 1))
    return out


class TooFewRuns(UserError, ValueError):
    """A study with fewer runs than its tests need (each test its own, at least 2)."""


#: the fewest runs any study can be judged on: its smallest plan, a study without aids, has
#: two tests (``plan``), each on its own runs, at least 2 of them (``consistency``); how many
#: an aided study needs follows from its aids' schedules (``planned``, before any run)
MIN_RUNS = 4


def enough_runs(sc):
    """Refuse, before any work, a study with fewer runs than its tests need (TooFewRuns):
    ``MIN_RUNS``, and for a study whose aids' schedules are known from the scenario
    (``planned``) 2 runs for each of its tests."""
    if sc.analysis.runs < MIN_RUNS:
        raise TooFewRuns(f"a check needs at least {MIN_RUNS} runs (two tests of 2 runs each, in "
                         f"its smallest study), got {sc.analysis.runs}")
    todo = planned(sc)
    if todo is not None and sc.analysis.runs < 2 * len(todo):
        raise TooFewRuns(f"this study's check has {len(todo)} tests, each on its own runs, at least "
                         f"2 of them: it needs at least {2 * len(todo)} runs, got {sc.analysis.runs}")


def powerful_enough(sc, needed, low_power=False):
    """Refuse (TooFewRuns, one line), before any work, a study with fewer runs than its tests
    need for their power (``runs_for_power``: ``needed``; None: not known before the runs),
    unless ``low_power`` (the command line's --low-power)."""
    if needed is not None and sc.analysis.runs < needed and not low_power:
        raise TooFewRuns(f"its tests need {needed} runs for a power of {consistency.POWER:g} each at "
                         f"its false-alarm rate against {consistency.ALTERNATIVE}; got "
                         f"{sc.analysis.runs} (--low-power judges them with fewer, at the power "
                         f"the report states)")


def record_times(sc):
    """(m,) the stored records' times [s from the end of the alignment], as the batch files
    hold them: the end of the alignment, then every output interval to the end, every
    ``decimate``-th kept (``runs.worker.run_batch``)."""
    timing = sc.timing()
    return (np.arange(int(round(timing.navigate_s / timing.output_s)) + 1) * timing.output_s)[::timing.decimate]


def scheduled_availability(sc, t):
    """(A, m) bool: whether each aid of ``sc`` measures at the update of each record t (m,)
    [s from the end of the alignment]: an epoch of its rate there (``sensors.aids.epochs``,
    matched to the microsecond as the models match them, ``measurements.epoch_keys``) and
    outside its outages; never at the first record (no update yet).  None with a plug-in
    aid (its schedule is its own), to be read from the runs instead."""
    from insbench.estimation.measurements import epoch_keys
    from insbench.scenario.aiding import AIDS as BUILT_IN
    from insbench.sensors import aids as sensor_aids
    from insbench.studies.study import aid_availability
    present = sc.aiding.present()
    if any(name not in BUILT_IN for name in present):
        return None
    t_nav = sc.alignment.duration_h * u.HOUR
    keys = epoch_keys(np.asarray(t) + t_nav)
    outside = aid_availability(sc, t)  # 1 outside the outages
    out = np.array([np.isin(keys, epoch_keys(sensor_aids.epochs(sec.rate_hz, t_nav, t_nav + sc.navigate_s)))
                    & (outside[name] == 1.0) for name, sec in present.items()])
    out[:, 0] = False
    return out


def planned(sc):
    """The study's tests (``plan``) known from the scenario before any run (its records'
    times and its aids' schedules: ``scheduled_availability``), or None where they are not
    (no aids: the alignment's two tests, ``MIN_RUNS``; a plug-in aid)."""
    if sc.aiding is None:
        return None
    t = record_times(sc)
    available = scheduled_availability(sc, t)
    return None if available is None else plan(t, available, list(sc.aiding.present()))


def plan(t, available, aids):
    """[(phase, statistic, record index, aid or None)]: the study's tests, in order."""
    tests = []
    for phase, k in _epochs(t, available):
        if phase == "end":
            tests.append((phase, f"coverage {COVERAGE_SIGMA:g} sigma", k, None))
            continue
        tests.append((phase, "NEES", k, None))
        if phase == "aided" or phase.startswith("recovery"):
            tests += [(phase, f"NIS {a}", k, a) for a in aids if available[aids.index(a), k]]
        if phase == "aided":
            tests += [(phase, f"whiteness {a}", k, a) for a in aids
                      if k > 0 and available[aids.index(a), k] and available[aids.index(a), k - 1]]
    return tests


def estimation_errors(nav_errors, x_hat, comp, b_g, b_a, blocks):
    """(N, m, k): the filter's estimate minus the truth of the judged states.

    nav_errors (N, m, 7): the INS's errors of ``errormodel.JUDGED`` [m, m, m/s, m/s, rad x 3]
    (the true navigation error state; after feedback the filter's estimate of it is x_hat's
    first 7, about zero); x_hat (N, m, k) the estimate, its first two in rad (scaled to
    metres here at the INS's radius, which differs from the truth's by 1e-6); comp (N, m, 6)
    the IMU compensation [gyro, accel]; b_g, b_a (N, 3) the drawn biases; blocks: the bias
    blocks judged, in order (``worker.bias_errors``: the true bias state is the bias left
    after compensation, b - comp).
    """
    k = x_hat.shape[-1]
    e = np.empty(x_hat.shape)
    R = earth.A  # x_hat's position part is zero after feedback; its scale hardly matters
    e[..., :2] = x_hat[..., :2] * R - nav_errors[..., :2]
    e[..., 2:7] = x_hat[..., 2:7] - nav_errors[..., 2:]
    e[..., 7:] = bias_errors(x_hat[..., 7:], comp, b_g, b_a, blocks)
    assert k == 7 + 3 * len(blocks)
    return e


def study_tests(e, P, nis, nun, t, available, aids, alpha):
    """The verdict's tests of one study.

    e (N, m, k): the estimation errors of the judged states (``estimation_errors``) at the
    records t (m,) [s]; P (N, m, k, k) the filter's covariance of them (``consistency.to_metres``); nis, nun (N, m, A) per
    aid its NIS and normalised first innovation (NaN where it gave nothing); available
    (A, m) bool; aids: the A names; alpha: the study's false-alarm rate.  Returns the list
    of ``consistency.Test``.
    """
    todo = plan(t, available, list(aids))
    groups = _groups(e.shape[0], todo, alpha)
    level = consistency.sidak(alpha, len(todo))
    out = []
    k = e.shape[2]
    for (phase, statistic, j, aid), g in zip(todo, groups):
        if statistic == "NEES":
            out.append(consistency.anees_test(e[g, j], P[g, j], level, phase, NEES_NAME[k > 7]))
        elif statistic.startswith("coverage"):
            out.append(consistency.coverage_test(e[g, j], P[g, j], COVERAGE_SIGMA, level, phase))
        elif statistic.startswith("NIS"):
            a = list(aids).index(aid)
            out.append(consistency.mean_chi2_test(nis[g, j, a], aid_rows(aid), level, phase, statistic))
        else:
            a = list(aids).index(aid)
            out.append(consistency.correlation_test(nun[g, j - 1, a], nun[g, j, a], level, phase,
                                                    statistic))
        out[-1].power = power_of(statistic, aid, len(g), level, k)
    return out


def power_of(statistic, aid, n, level, k=len(errormodel.JUDGED)):
    """The power of one of a plan's tests (``plan``'s statistic and aid) on n runs at
    ``level`` against ``consistency.ALTERNATIVE``; k: the judged states (the NEES's dof, the
    components the coverage counts per run)."""
    if statistic.startswith("NEES"):
        return consistency.chi2_power(n, k, level)
    if statistic.startswith("coverage"):
        return consistency.coverage_power(n, k, COVERAGE_SIGMA, level)
    if statistic.startswith("NIS"):
        return consistency.chi2_power(n, aid_rows(aid), level)
    return consistency.correlation_power(n, level)


def runs_each_needs(todo, alpha, k=len(errormodel.JUDGED)):
    """The runs each test of the plan ``todo`` needs for ``consistency.POWER`` against
    ``consistency.ALTERNATIVE`` at its Sidak level (k judged states: the navigation errors
    alone before the runs say which bias states the filter has; more states, more power)."""
    level = consistency.sidak(alpha, len(todo))
    return [consistency.runs_for_power(lambda n: power_of(statistic, aid, n, level, k),
                                       start=4 if statistic.startswith("whiteness") else 2)
            for _, statistic, _, aid in todo]


def _groups(n_runs, todo, alpha):
    """The runs of each test of ``todo`` (``consistency.sized_groups`` by ``runs_each_needs``)."""
    try:
        return consistency.sized_groups(n_runs, runs_each_needs(todo, alpha))
    except ValueError as err:
        raise TooFewRuns(str(err)) from None


#: the plan of a study without aids: at the end of the fine alignment (``alignment_tests``)
ALIGNMENT_PLAN = [("alignment", "NEES", 0, None), ("alignment", f"coverage {COVERAGE_SIGMA:g} sigma", 0, None)]


def runs_for_power(sc, alpha):
    """The runs a check of ``sc`` needs for every test to have ``consistency.POWER`` against
    ``consistency.ALTERNATIVE`` at the false-alarm rate ``alpha``: the sum of its tests'
    needs (``runs_each_needs`` of ``planned``, or the alignment's two tests without aids); None
    where the plan is not known before the runs (a plug-in aid)."""
    todo = ALIGNMENT_PLAN if sc.aiding is None else planned(sc)
    return None if todo is None else int(sum(runs_each_needs(todo, alpha)))


def _sub_states(k, blocks):
    """[(name, index array)] into the judged states (k of them; ``blocks`` after JUDGED): the
    sub-states of ``errormodel.JUDGED_SUB_STATES``, then each bias block."""
    out = [(name, np.array([errormodel.JUDGED.index(i) for i in idx]))
           for name, idx in errormodel.JUDGED_SUB_STATES]
    n = len(errormodel.JUDGED)
    out += [(b, np.arange(n + 3 * i, n + 3 * i + 3)) for i, b in enumerate(blocks)]
    assert k == n + 3 * len(blocks)
    return out


def _nees_diagnostics(e, P, blocks, alpha, phase):
    """The NEES of each sub-state of e (N, k), P (N, k, k), all runs, at level alpha."""
    return [consistency.anees_test(e[:, i], P[:, i][:, :, i], alpha, phase, f"NEES {name}")
            for name, i in _sub_states(e.shape[1], blocks)]


def _coverage_diagnostics(e, P, alpha, phase):
    return [consistency.coverage_test(e, P, c, alpha, phase) for c in DIAGNOSTIC_SIGMAS]


def study_diagnostics(e, P, nun, t, available, aids, alpha, blocks):
    """The diagnostics of one study (module docstring): arguments as ``study_tests``'s (nun
    the normalised first innovations), blocks the bias blocks judged.  All runs, each at
    level alpha."""
    out = []
    for phase, j in _epochs(t, available):
        if phase == "end":
            out += _coverage_diagnostics(e[:, j], P[:, j], alpha, phase)
            continue
        out += _nees_diagnostics(e[:, j], P[:, j], blocks, alpha, phase)
        if phase != "aided":
            continue
        for a, aid in enumerate(aids):
            for lag in range(1, WHITENESS_LAGS + 1):
                if j - lag >= 0 and np.all(available[a, j - lag:j + 1]):
                    out.append(consistency.correlation_test(nun[:, j - lag, a], nun[:, j, a], alpha,
                                                            phase, f"whiteness {aid} lag {lag}"))
    return out


@dataclass
class Judgement:
    """A study's verdict tests (``study_tests``) and its diagnostics (``study_diagnostics``)."""
    tests: list
    diagnostics: list


def _judge(e, P, nis, nun, t, available, aids, alpha, blocks):
    return Judgement(study_tests(e, P, nis, nun, t, available, aids, alpha),
                     study_diagnostics(e, P, nun, t, available, list(aids), alpha, blocks))


def _judged_errors(north, east, v_N, v_E, phi):
    """(N, m, 7) in the order of ``errormodel.JUDGED``; phi (N, m, 3)."""
    return np.stack([north, east, v_N, v_E, phi[..., 0], phi[..., 1], phi[..., 2]], axis=-1)


def from_result(res, aids, alpha, errors="batch"):
    """The tests of a ``runs.run.RunResult`` of an aided batch (its runs one study); errors:
    the runs' drawn biases (an object with b_g, b_a (N, 3)) to judge the bias states too,
    "batch" for the result's own (``res.imu_errors``), None for the navigation errors alone."""
    if isinstance(errors, str):
        errors = res.imu_errors
    e = res.errors()
    lat, h = res.truth[:, 1], res.truth[:, 3]
    nav = _judged_errors(e["north"], e["east"], e["v_N"], e["v_E"], e["phi"])
    k = 7 if errors is None else res.nav_x.shape[-1]
    est = estimation_errors(nav, res.nav_x[..., :k], res.nav_comp, None if errors is None else errors.b_g,
                            None if errors is None else errors.b_a,
                            () if errors is None else res.judged_blocks)
    P = consistency.to_metres(res.nav_P, lat, h)[..., :k, :k]
    nis = res.nav_nis
    return _judge(est, P, nis, res.nav_nun, res.truth[:, 0] - res.truth[0, 0],
                  np.isfinite(nis[0]).T, aids, alpha, () if errors is None else res.judged_blocks)


def alignment_tests(e, P, alpha, blocks):
    """The judgement of a study without aids, at the end of the fine alignment: the NEES of
    the judged states and their coverage within +-2 sigma, each on its own runs; its
    diagnostics, the sub-states' NEES and the coverage within +-1, 2, 3 sigma.  e (N, k)
    estimation errors, P (N, k, k), blocks the bias blocks judged."""
    groups = _groups(len(e), ALIGNMENT_PLAN, alpha)
    level = consistency.sidak(alpha, 2)
    k = e.shape[1]
    tests = [consistency.anees_test(e[groups[0]], P[groups[0]], level, "alignment", NEES_NAME[k > 7]),
             consistency.coverage_test(e[groups[1]], P[groups[1]], COVERAGE_SIGMA, level, "alignment")]
    for (_, statistic, _, aid), g, test in zip(ALIGNMENT_PLAN, groups, tests):
        test.power = power_of(statistic, aid, len(g), level, k)
    return Judgement(tests, _nees_diagnostics(e, P, blocks, alpha, "alignment")
                     + _coverage_diagnostics(e, P, alpha, "alignment"))


def from_results_dir(sc, out, alpha):
    """The tests of a finished study in ``out`` (its batch files), the bias states included;
    for a study without aids, those of the fine alignment (``alignment_tests``)."""
    from pathlib import Path
    from insbench.runs import storage
    found = storage.select(storage.scan(Path(out), sc.run_identity()), sc.analysis.runs)[0]
    if not found:
        raise storage.OutputError(f"{out}: no finished runs to judge")
    with zipfile.ZipFile(found[0][0]) as z:
        if "judged_blocks.npy" not in z.namelist():
            raise storage.OutputError(f"{out}: its runs were made by an insbench without the "
                                      f"consistency data; judge a fresh results folder (--out)")

    def read(key):
        return np.concatenate([np.array(storage.mapped(p, key)[:len(ids)]) for p, ids in found])
    phi = np.stack([read(f"phi_{a}") for a in "NED"], axis=-1)
    nav = _judged_errors(read("north"), read("east"), read("v_N"), read("v_E"), phi)
    blocks = tuple(errormodel.JUDGED_BLOCKS[i] for i in np.array(storage.mapped(found[0][0], "judged_blocks")))
    lat0 = np.array(storage.mapped(found[0][0], "truth_lat"))[:1]
    if sc.aiding is None:
        try:
            est = estimation_errors(nav[:, :1], read("align_x_judged")[:, None], read("align_comp")[:, None],
                                    read("b_g"), read("b_a"), blocks)[:, 0]
            P = consistency.to_metres(read("align_P_judged")[:, None], lat0, sc.site.height_m)[:, 0]
            return alignment_tests(est, P, alpha, blocks)
        except ValueError as err:
            raise TooFewRuns(str(err)) from None
    aids = list(sc.aiding.present())
    est = estimation_errors(nav, read("x_judged"), read("comp"), read("b_g"), read("b_a"), blocks)
    t = np.array(storage.mapped(found[0][0], "t"))
    lat = np.array(storage.mapped(found[0][0], "truth_lat"))
    nis = np.stack([read(f"nis_{a}") for a in aids], axis=-1)
    nun = np.stack([read(f"nun_{a}") for a in aids], axis=-1)
    available = np.isfinite(nis[0]).T
    before, found_plan = planned(sc), plan(t, available, aids)
    if before is not None and before != found_plan:  # what enough_runs counted
        raise RuntimeError(f"{out}: the check planned {[p[:2] for p in before]} from the scenario "
                           f"but its runs give {[p[:2] for p in found_plan]}")
    return _judge(est, consistency.to_metres(read("P_judged"), lat, sc.site.height_m), nis, nun, t,
                  available, aids, alpha, blocks)


def out_dir(sc, root):
    """A study's folder under ``root``: <root>/<name>_<filter label>."""
    from insbench.studies.compare import label
    return f"{root}/{sc.name}_{label(sc.filter_name)}"


def check(sc, out, alpha, workers=None, cluster="processes", progress=True, force=False,
          recording=True):
    """Run the study of ``sc`` into ``out`` (resumed where it is there) and judge it: the
    JSON-able {"scenario", "filter", "runs", "pass", "results" (the folder), "tests" (each
    with its "power" against "alternative"), "diagnostics", "outputs", "alternative",
    "runs_for_power" (``runs_for_power``; None: a plug-in aid)}; the judgement goes into the study's verdict (``summary.json``,
    and the recording's verdict panel unless ``recording`` is false)."""
    from insbench.studies import study
    enough_runs(sc)  # before any run (the command line asks it of every study first)
    judged = []  # (the judgement, its verdict), made once from the finished runs

    def judge(sc_, out_):
        j = from_results_dir(sc_, out_, alpha)
        judged.append((j, consistency.verdict(j.tests, alpha)))
        return judged[-1][1]
    s = study.run_scenario(sc, out, workers=workers, cluster=cluster, progress=progress,
                           force=force, recording=recording, judge=judge)
    j, v = judged[-1]
    return {"scenario": sc.name, "filter": sc.filter_name, "runs": s["runs"], "pass": v["pass"],
            "results": str(out), "tests": v["tests"],
            "diagnostics": [d.as_dict() for d in j.diagnostics],
            "alternative": consistency.ALTERNATIVE, "runs_for_power": runs_for_power(sc, alpha),
            "outputs": {k: s["outputs"][k] for k in ("recording", "summary") if k in s["outputs"]}}


def table(report):
    """The verdicts as text (``outputs.reports.check_text``): a table per study, then its
    diagnostics outside their bands (all of them are in the JSON document)."""
    from insbench.outputs import reports
    return reports.check_text(report)
