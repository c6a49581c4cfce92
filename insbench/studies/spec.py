"""The largest sensor spec that meets a TRMS target on a scenario, by its covariance analysis.

The solved error terms (the scenario's error keys, e.g. ``gyro_bias_dph``, ``arw_dpsh``)
are tied to one scale k: term_i = ratio_i k (the paper ties the gyro bias and the random walk,
ratio 1: the same number in deg/h and deg/sqrt(h)); every other term keeps the scenario's
value.  TRMS(k) over [0, T] is found by the scenario's covariance analysis
(``study.covariance_trms``: its alignment, or the ``align`` given; an aided scenario's
closed loop with its aids), and the root of TRMS(k) = target by iteration on the quadratic model

    TRMS^2(k) = a + b k^2   (a: the other terms' share, b k^2 the solved terms'),

fitted through the last two runs (the first two at the scenario's values and half or twice
them), which is exact when the analysis is linear in the solved terms' variances (``align``
"independent" or "none": the answer after the first two runs, checked by a third); with the
project's alignment filter its gains depend on the spec too, and the refit converges in a
few runs.  (k = 0 is not run: with the solved terms at zero the state layout loses their
blocks and the covariance becomes singular.)  The closed-form solver (``analysis.index.solve_spec``) is the stationary,
independent-alignment special case.
"""

import numpy as np

from insbench.errors import UserError
from insbench import units as u
from insbench.runs.progress import step
from insbench.studies.study import covariance_trms
from insbench.scenario import Scenario
from insbench.scenario.schema import Errors, ErrorTerms

MAX_ITERATIONS = 12


class SpecError(UserError, ValueError):
    """A spec that cannot be solved for (one line for the user)."""


def with_terms(sc: Scenario, terms):
    """The scenario with its error terms replaced by ``terms`` (the keys of
    ``schema.ErrorTerms``; a trial value is not held to the schema's bounds)."""
    errors = Errors.model_construct(set="section4", preset=None,
                                    section4=ErrorTerms.model_construct(**terms),
                                    additional=ErrorTerms())
    return sc.model_copy(update={"errors": errors})


def solve(sc: Scenario, target_m, hours, keys, ratios=None, align="filter", rtol=1e-4):
    """{"values": {key: value in the key's unit}, "scale", "trms_nmi", "runs", "history"}:
    the terms ``keys`` (tied by ``ratios``, default 1 each) that make the TRMS over the
    first ``hours`` of navigation equal ``target_m`` [m] within ``rtol``."""
    terms = sc.errors.terms().model_dump()
    keys = list(keys)
    unknown = [k for k in keys if k not in ErrorTerms.model_fields or k.endswith("_tau_s")]
    if unknown or not keys:
        raise SpecError(f"--solve: expected error keys of the scenario (one or more of "
                        f"{', '.join(k for k in ErrorTerms.model_fields if not k.endswith('_tau_s'))}), "
                        f"got {','.join(unknown) or 'none'}")
    ratios = [1.0] * len(keys) if ratios is None else [float(r) for r in ratios]
    if len(ratios) != len(keys) or min(ratios) <= 0:
        raise SpecError(f"--ratio: expected {len(keys)} positive numbers, one per --solve key")
    if hours > sc.navigation.duration_h:
        raise SpecError(f"--hours: expected at most the scenario's navigation duration, "
                        f"{sc.navigation.duration_h:g} h, got {hours:g}")
    if sc.aiding is not None and align != "filter":
        raise SpecError(f"--align {align}: an aided scenario's covariance follows its alignment "
                        f"filter (--align filter)")
    history = []

    def trms(k):
        trial = with_terms(sc, {**terms, **{key: k * r for key, r in zip(keys, ratios)}})
        with step(f"spec: covariance run {len(history) + 1} (at most {MAX_ITERATIONS + 2}), "
                  f"{keys[0]} = {k * ratios[0]:.4g}"):
            _, cres, _ = covariance_trms(trial, align)
        j = int(round(hours * u.HOUR / (cres.t[1] - cres.t[0])))
        history.append((float(k), float(cres.trms_curve[j] / u.NMI)))
        return float(cres.trms_curve[j])

    k1 = terms[keys[0]] / ratios[0] if terms[keys[0]] > 0 else 1e-3
    t1 = trms(k1)
    k2 = k1 * (0.5 if t1 > target_m else 2.0)
    t2 = trms(k2)
    for _ in range(MAX_ITERATIONS):
        b = (t1 * t1 - t2 * t2) / (k1 * k1 - k2 * k2)  # the model through the last two runs
        a = t1 * t1 - b * k1 * k1
        if b <= 0:
            raise SpecError(f"the TRMS does not grow with {', '.join(keys)}: no largest spec")
        if a >= target_m ** 2:
            others = "other error terms" + (" and its gravity field" if sc.gravity is not None else "")
            raise SpecError(f"the scenario's {others} alone give {np.sqrt(a) / u.NMI:.4g} "
                            f"nmi TRMS in {hours:g} h, more than the target {target_m / u.NMI:.4g} nmi")
        k = float(np.sqrt((target_m ** 2 - a) / b))
        t = trms(k)
        if abs(t / target_m - 1.0) <= rtol:
            break
        (k2, t2), (k1, t1) = (k1, t1), (k, t)
    else:
        raise SpecError(f"the spec did not converge in {len(history)} covariance runs "
                        f"(last: {history[-1][1]:.4g} nmi at scale {history[-1][0]:.4g})")
    return {"values": {key: k * r for key, r in zip(keys, ratios)}, "scale": k,
            "trms_nmi": t / u.NMI, "runs": len(history), "history": history}
