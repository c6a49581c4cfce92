"""The consistency tests' power against their stated alternatives, checked by simulation
(fixed seeds; the tolerances are 4 standard errors of a binomial share of the trials), and
the runs shared among a study's tests by what each needs for that power."""

import numpy as np
import pytest
from scipy import stats

from insbench.analysis import consistency as c

TRIALS = 20000
LEVEL = 0.01  # a level whose rejections are common enough to count in TRIALS trials


def _se(p):
    return np.sqrt(p * (1 - p) / TRIALS)


def _band(test):
    """The band of a ``consistency`` test, the same for every trial (the code under test's)."""
    return test.low, test.high


@pytest.mark.parametrize("n, dof, ratio", [(5, 7, 2.0), (12, 3, 2.0), (20, 1, 1.5), (8, 7, 1.0)])
def test_chi2_power_is_the_rejection_rate_under_the_alternative(n, dof, ratio):
    """n runs of NEES values whose true covariance is ``ratio`` x the filter's: each run's
    NEES is ratio x chi2(dof); the share of trials whose mean falls outside the mean test's
    band is the closed-form power (ratio 1: the level itself)."""
    rng = np.random.default_rng(11)
    values = ratio * rng.chisquare(dof, size=(TRIALS, n))
    low, high = _band(c.mean_chi2_test(values[0], dof, LEVEL, "p", "NEES"))
    mean = values.mean(axis=1)
    rejected = np.mean((mean < low) | (mean > high))
    p = c.chi2_power(n, dof, LEVEL, ratio)
    assert abs(rejected - p) <= 4 * _se(p) + 1e-9, (rejected, p)
    if ratio == 1.0:
        assert p == pytest.approx(LEVEL, rel=1e-6)


@pytest.mark.parametrize("n, rho", [(12, 0.5), (30, 0.5), (60, 0.3)])
def test_correlation_power_is_the_rejection_rate_under_a_true_correlation(n, rho):
    """Normalised innovations of two records correlated by rho over n runs: the share of
    trials whose correlation (about the known zero mean, as ``correlation_test``'s) falls
    outside its band is Fisher's-z power, within 4 standard errors and the approximation's
    stated 0.01."""
    rng = np.random.default_rng(12)
    a = rng.standard_normal((TRIALS, n))
    b = rho * a + np.sqrt(1 - rho * rho) * rng.standard_normal((TRIALS, n))
    low, high = _band(c.correlation_test(a[0], b[0], LEVEL, "p"))
    r = np.sum(a * b, axis=1) / np.sqrt(np.sum(a * a, axis=1) * np.sum(b * b, axis=1))
    rejected = np.mean((r < low) | (r > high))
    p = c.correlation_power(n, LEVEL, rho)
    assert abs(rejected - p) <= 4 * _se(p) + 0.01, (rejected, p)


@pytest.mark.parametrize("n, k, ratio", [(3, 7, 2.0), (10, 7, 1.3)])
def test_coverage_power_is_the_rejection_rate_under_the_alternative(n, k, ratio):
    """Errors of n runs of k states whose true covariance is ``ratio`` x the filter's (the
    identity): the share of trials whose share inside +-2 sigma falls outside the coverage
    test's band is the exact binomial power."""
    rng = np.random.default_rng(13)
    e = np.sqrt(ratio) * rng.standard_normal((TRIALS, n, k))
    low, high = _band(c.coverage_test(e[0], np.eye(k), 2.0, LEVEL, "p"))
    inside = np.mean(np.abs(e) <= 2.0, axis=(1, 2))
    rejected = np.mean((inside < low - 1e-12) | (inside > high + 1e-12))
    p = c.coverage_power(n, k, 2.0, LEVEL, ratio)
    assert abs(rejected - p) <= 4 * _se(p) + 1e-9, (rejected, p)


def test_runs_for_power_is_the_fewest_that_reach_it():
    """The count returned reaches the target, one fewer does not (the NEES of 7 states at a
    Sidak level of 8 tests: 9 runs)."""
    level = c.sidak(0.01, 8)
    n = c.runs_for_power(lambda m: c.chi2_power(m, 7, level))
    assert c.chi2_power(n, 7, level) >= c.POWER > c.chi2_power(n - 1, 7, level)


@pytest.mark.parametrize("n_runs, needs", [(152, [9, 9, 21, 58, 9, 9, 21, 16]), (200, [9, 58, 16]),
                                           (16, [9, 9, 21, 58, 9, 9, 21, 16]), (7, [3, 30, 1])])
def test_sized_groups_share_the_runs_by_need(n_runs, needs):
    """Disjoint, covering every run, each at least 2; with at least the needs' sum every test
    has its need, and a larger need never gets fewer runs."""
    groups = c.sized_groups(n_runs, needs)
    flat = np.concatenate(groups)
    assert sorted(flat.tolist()) == list(range(n_runs))
    sizes = [len(g) for g in groups]
    assert min(sizes) >= 2
    if n_runs >= sum(max(x, 2) for x in needs):
        assert all(s >= max(x, 2) for s, x in zip(sizes, needs)), (sizes, needs)
    order = np.argsort(needs, kind="stable")
    assert all(sizes[i] <= sizes[j] + 1 for i, j in zip(order[:-1], order[1:]))
    with pytest.raises(ValueError, match="at least"):
        c.sized_groups(2 * len(needs) - 1, needs)


def test_equal_needs_deal_the_interleaved_groups():
    """Equal needs (or runs too few for any need) give the equal interleaved groups of
    ``consistency.groups`` (run r to test r mod k): a study judged before power sizing is
    judged on the same runs."""
    for n_runs, needs in ((40, [9, 9, 21, 58, 9, 9, 21, 16]), (30, [4, 4, 4])):
        got = c.sized_groups(n_runs, needs)
        want = c.groups(n_runs, len(needs))
        assert all(np.array_equal(a, b) for a, b in zip(got, want))
