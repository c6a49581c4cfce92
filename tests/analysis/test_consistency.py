"""The consistency statistics and the verdict's false-alarm rate, on a linear-Gaussian toy
whose statistics are exact: a constant-velocity Kalman filter (position, velocity; position
measured), the truth drawn from the filter's own model.

For that filter e ~ N(0, P) and nu ~ N(0, S) exactly at every epoch, so per run NEES ~
chi^2(2), NIS ~ chi^2(1) (KS tests, p > 0.01 at fixed seeds), and a study's verdict fails
with probability exactly alpha (disjoint run groups, Sidak): its false-fail rate over many
studies lies in the binomial 99 % band around alpha.
"""

import numpy as np
import pytest
from scipy import stats

from insbench.analysis import consistency as c

F = np.array([[1.0, 1.0], [0.0, 1.0]])
Q = np.array([[1 / 3, 1 / 2], [1 / 2, 1.0]]) * 0.01  # white acceleration, dt = 1
H = np.array([[1.0, 0.0]])
R = np.array([[0.25]])
P0 = np.diag([1.0, 0.1])


def toy(runs, epochs, rng, P_scale=1.0):
    """e (runs, epochs, 2), P (epochs, 2, 2) (reported: times P_scale), nu (runs, epochs, 1),
    S (epochs, 1, 1) of the toy filter, all runs at once (P and S do not depend on data)."""
    x = rng.multivariate_normal(np.zeros(2), P0, runs)
    xh = np.zeros((runs, 2))
    P = P0.copy()
    Lq = np.linalg.cholesky(Q)
    es, Ps, nus, Ss = [], [], [], []
    for _ in range(epochs):
        x = x @ F.T + rng.standard_normal((runs, 2)) @ Lq.T
        xh = xh @ F.T
        P = F @ P @ F.T + Q
        z = x @ H.T + np.sqrt(R[0, 0]) * rng.standard_normal((runs, 1))
        nu = z - xh @ H.T
        S = H @ P @ H.T + R
        K = P @ H.T @ np.linalg.inv(S)
        xh = xh + nu @ K.T
        P = (np.eye(2) - K @ H) @ P
        es.append(xh - x), Ps.append(P * P_scale), nus.append(nu), Ss.append(S * P_scale)
    return np.stack(es, 1), np.array(Ps), np.stack(nus, 1), np.array(Ss)


def test_nees_and_nis_of_an_exact_filter_follow_their_chi_square():
    """2000 runs, epoch 20: per-run NEES against chi^2(2), NIS against chi^2(1) (KS)."""
    e, P, nu, S = toy(2000, 20, np.random.default_rng(1))
    assert stats.kstest(c.nees(e[:, -1], P[-1]), stats.chi2(2).cdf).pvalue > 0.01
    assert stats.kstest(c.nees(nu[:, -1], S[-1]), stats.chi2(1).cdf).pvalue > 0.01
    # and the coverage and whiteness tests pass it at 1 %
    assert c.coverage_test(e[:, -1], P[-1], 1.0, 0.01, "toy").passed
    assert c.whiteness_test(nu[:, -2], np.broadcast_to(S[-2], (2000, 1, 1)), nu[:, -1],
                            np.broadcast_to(S[-1], (2000, 1, 1)), 0.01, "toy").passed


@pytest.mark.parametrize("scale", [0.5, 2.0])
def test_a_filter_that_reports_half_or_twice_its_covariance_fails(scale):
    """Too optimistic and too pessimistic are both inconsistent: with the reported P (and S)
    scaled by 0.5 or 2, 100 runs fail the ANEES and ANIS tests at 1 % (the band for 100 runs
    of chi^2(2) / 2 is about 0.75 .. 1.29; the value is near 2 or 0.5)."""
    e, P, nu, S = toy(100, 20, np.random.default_rng(2), P_scale=scale)
    assert not c.anees_test(e[:, -1], P[-1], 0.01, "toy").passed
    assert not c.anees_test(nu[:, -1], S[-1], 0.01, "toy", "NIS").passed
    assert not c.coverage_test(e[:, -1], P[-1], 1.0, 0.01, "toy").passed


def test_the_verdict_fails_a_consistent_filter_at_its_stated_rate():
    """2000 toy studies of 60 runs, each with 6 tests (NEES, NIS and whiteness at two epochs
    10 steps apart), every test on its own 10 runs at the Sidak level: at alpha = 5 % the
    false-fail rate lies in the binomial 99 % band around 5 % (about 3.8 .. 6.3 %)."""
    rng = np.random.default_rng(3)
    alpha, studies, runs, k = 0.05, 2000, 60, 6
    level = c.sidak(alpha, k)
    fails = 0
    for _ in range(studies):
        e, P, nu, S = toy(runs, 21, rng)
        g = c.groups(runs, k)
        Sb = [np.broadcast_to(S[j], (len(g[0]), 1, 1)) for j in range(21)]
        tests = [c.anees_test(e[g[0], 10], P[10], level, "a"),
                 c.anees_test(e[g[1], 20], P[20], level, "b"),
                 c.anees_test(nu[g[2], 10], S[10], level, "a", "NIS"),
                 c.anees_test(nu[g[3], 20], S[20], level, "b", "NIS"),
                 c.whiteness_test(nu[g[4], 9], Sb[9], nu[g[4], 10], Sb[10], level, "a"),
                 c.whiteness_test(nu[g[5], 19], Sb[19], nu[g[5], 20], Sb[20], level, "b")]
        fails += not c.verdict(tests, alpha)["pass"]
    lo, hi = stats.binom(studies, alpha).ppf(0.005), stats.binom(studies, alpha).isf(0.005)
    assert lo <= fails <= hi, (fails, lo, hi)


def test_too_few_runs_for_the_tests_is_refused():
    with pytest.raises(ValueError, match="at least 12 runs"):
        c.groups(10, 6)
