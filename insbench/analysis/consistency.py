"""Consistency of a filter against its own covariance: NEES, NIS, whiteness, coverage, and a
verdict with a stated false-alarm rate.

For a consistent filter the estimation error e (k,) of N independent runs at one epoch is
N(0, P) with the filter's own P, so

* NEES: sum over runs of e^T P^-1 e ~ chi^2(N k)  (ANEES = that / N, band from chi^2);
* NIS: the same for an aid's innovation nu (m,) with its covariance S = H P H^T + R;
* whiteness: the normalised innovations of two consecutive epochs are independent, so
  their sample correlation over the runs, r, has sqrt(N - 2) r / sqrt(1 - r^2) ~ t(N - 2);
* coverage: the whitened components L^-1 e (L L^T = P) are independent N(0, 1), so the
  count inside +-c of n of them is Binomial(n, erf(c / sqrt 2)).

Each of these is exact at one epoch.  Epochs of one run are correlated, so tests at many
epochs of the same runs are not independent and a per-epoch Bonferroni is wrong (and
blind to how wrong).  **The verdict's design:** every test of a study is made on its own
disjoint group of runs (``groups``), at one epoch; runs are independent, so the tests are,
and with K tests each at alpha_1 = 1 - (1 - alpha)^(1/K) (Sidak) a consistent filter fails
the study with probability exactly alpha.  The price is power: each test sees its own
share of the runs.

**Power** (``chi2_power``, ``correlation_power``, ``coverage_power``): the probability that
a test fails a filter that is wrong by a stated alternative (``ALTERNATIVE``): its
covariance half the true one (the true errors' and innovations' covariance ``RATIO`` = 2
times the filter's: its sigmas 29 % too small), or its normalised innovations correlated
from one record to the next by ``RHO`` = 0.5 (an unmodelled time-correlated error).  Each
test's runs are sized to reach ``POWER`` = 0.8 at its Sidak level (``runs_for_power``;
``sized_groups`` shares the runs in proportion to what each test needs): a chi-square test
needs few runs, the lag-one correlation many.
"""

from dataclasses import dataclass

import numpy as np

from insbench import earth

# scipy.stats and scipy.special are imported where a test is computed, not here: importing
# them costs about 1 s of each process's start, and the Monte-Carlo's worker processes,
# which compute NEES and NIS (``nees``) but never a test, import this module


@dataclass
class Test:
    """One test's outcome: its phase and statistic, the value and its two-sided band at the
    test's own level, and the p-value (two-sided)."""
    phase: str
    statistic: str
    value: float
    low: float
    high: float
    p: float
    runs: int
    power: float = None  # against ``ALTERNATIVE``, at its level and runs (where stated)

    @property
    def passed(self):
        return bool(self.low <= self.value <= self.high)

    def as_dict(self):
        return {"phase": self.phase, "statistic": self.statistic, "value": self.value,
                "low": self.low, "high": self.high, "pass": self.passed, "p": self.p,
                "runs": self.runs, "power": self.power}


def sidak(alpha, k):
    """The level of each of k independent tests for a family-wise level alpha."""
    return 1.0 - (1.0 - alpha) ** (1.0 / k)


def groups(n_runs, k):
    """k disjoint groups of the run indices 0..n_runs-1 (interleaved: group g = g, g + k, ...),
    each at least 2 runs; raises ValueError if there are too few runs."""
    if n_runs < 2 * k:
        raise ValueError(f"a study of {k} tests needs at least {2 * k} runs (each test its own "
                         f"runs, at least 2), got {n_runs}")
    return [np.arange(g, n_runs, k) for g in range(k)]


#: the alternatives a test's power is stated against (module docstring), and the power
#: the runs are sized for
RATIO, RHO, POWER = 2.0, 0.5, 0.8
ALTERNATIVE = (f"the true covariance {RATIO:g} x the filter's (NEES, NIS, coverage) or a lag-one "
               f"correlation of {RHO:g} (whiteness)")


def sized_groups(n_runs, needs):
    """Disjoint groups of the run indices 0..n_runs-1, one per test in order, by ``needs``
    (the runs each test needs for its power, ``runs_for_power``; at least 2): from
    sum(needs) runs on each test has its need and the rest in proportion to it; below, the
    runs fill the tests up to a common level (each its need or that level, whichever is
    less: equal groups when the runs are few, the tests that need few at their power first);
    the rounding left to the largest remainders.  The runs are dealt round the tests in turn
    (independent runs: any disjoint split keeps the tests independent; equal sizes give
    ``groups``'s).  Raises ValueError if n_runs < 2 per test."""
    needs = np.maximum(np.asarray(needs, dtype=float), 2.0)
    k = len(needs)
    if n_runs < 2 * k:
        raise ValueError(f"a study of {k} tests needs at least {2 * k} runs (each test its own "
                         f"runs, at least 2), got {n_runs}")
    if n_runs >= needs.sum():  # each its need, the rest in proportion to it
        share = needs * (n_runs / needs.sum())
    else:  # filled up to a common level: each test its need or that level, whichever is less
        lo, hi = 2.0, float(needs.max())
        for _ in range(60):  # bisection on the level: sum(min(needs, level)) = n_runs
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if np.minimum(needs, mid).sum() < n_runs else (lo, mid)
        share = np.minimum(needs, hi)
    sizes = np.floor(share).astype(int)
    for i in np.argsort(-(share - sizes), kind="stable")[:n_runs - int(sizes.sum())]:
        sizes[i] += 1
    # dealt round the tests like cards, a test leaving the round once full: equal sizes give
    # the interleaved groups of ``groups`` (run r to test r mod k)
    out, left, r = [[] for _ in sizes], sizes.copy(), 0
    while r < n_runs:
        for i in range(k):
            if left[i] > 0:
                out[i].append(r)
                left[i] -= 1
                r += 1
    return [np.array(g, dtype=int) for g in out]


def chi2_power(n, dof, level, ratio=RATIO):
    """Power of the mean-of-chi-square test (``mean_chi2_test``, n runs of dof each, level)
    when the true covariance is ``ratio`` times the filter's: then n x mean = ratio x
    chi2(n dof), outside the band (low, high) with probability F(low / ratio) + S(high / ratio)."""
    from scipy import stats
    low, high = stats.chi2.ppf(level / 2, n * dof), stats.chi2.isf(level / 2, n * dof)
    return float(stats.chi2.cdf(low / ratio, n * dof) + stats.chi2.sf(high / ratio, n * dof))


def correlation_power(n, level, rho=RHO):
    """Power of ``correlation_test`` over n runs at ``level`` against a true correlation rho,
    by Fisher's z (atanh r about atanh rho, standard deviation 1 / sqrt(n - 3); an
    approximation, within 0.01 of the exact power from n = 10 on)."""
    from scipy import stats
    if n < 4:
        return 0.0
    t = stats.t.isf(level / 2, n - 1)
    r_hi = t / np.sqrt(n - 1 + t * t)  # the band on r (symmetric)
    s = 1.0 / np.sqrt(n - 3)
    z, z_hi = np.arctanh(rho), np.arctanh(r_hi)
    return float(stats.norm.sf((z_hi - z) / s) + stats.norm.cdf((-z_hi - z) / s))


def coverage_power(n, k, c, level, ratio=RATIO):
    """Power of ``coverage_test`` (n runs of k whitened components, within +-c) when the true
    covariance is ``ratio`` times the filter's: each component inside with probability
    erf(c / sqrt(2 ratio)) instead of erf(c / sqrt 2), the count binomial (exact)."""
    from scipy import special, stats
    m = n * k
    q, q1 = special.erf(c / np.sqrt(2.0)), special.erf(c / np.sqrt(2.0 * ratio))
    b = stats.binom
    low, high = b.ppf(level / 2, m, q), b.isf(level / 2, m, q)
    return float(b.cdf(low - 1, m, q1) + b.sf(high, m, q1))


def runs_for_power(power, target=POWER, start=2, limit=10000):
    """The fewest runs n >= start with ``power(n)`` >= target (power rises with n)."""
    for n in range(start, limit + 1):
        if power(n) >= target:
            return n
    raise ValueError(f"no run count up to {limit} reaches a power of {target:g}")


def _two_sided(family, df, value, level):
    """(low, high, p) of a two-sided test of ``value`` at ``level`` under ``family(df)``
    (scipy.stats chi2 or t; called unfrozen: freezing one costs more than the test)."""
    low, high = family.ppf(level / 2, df), family.isf(level / 2, df)
    p = float(min(1.0, 2.0 * min(family.cdf(value, df), family.sf(value, df))))
    return float(low), float(high), p


def nees(e, P):
    """e^T P^-1 e per run: e (N, k), P (N, k, k) (or (k, k), shared)."""
    P = np.broadcast_to(P, e.shape + e.shape[-1:])
    return np.einsum("ri,ri->r", e, np.linalg.solve(P, e[..., None])[..., 0])


def anees_test(e, P, level, phase, statistic="NEES"):
    """The ANEES of N runs at one epoch against chi^2(N k) / N (module docstring)."""
    return mean_chi2_test(nees(e, P), e.shape[1], level, phase, statistic)


def mean_chi2_test(values, dof, level, phase, statistic):
    """The mean over N runs of chi^2(dof) values (a NEES or NIS per run) against
    chi^2(N dof) / N."""
    from scipy import stats
    N = len(values)
    value = float(np.mean(values))
    low, high, p = _two_sided(stats.chi2, N * dof, N * value, level)
    return Test(phase, statistic, value, low / N, high / N, p, N)


def whiteness_test(nu_a, S_a, nu_b, S_b, level, phase, statistic="whiteness"):
    """Lag-one correlation over runs of an aid's normalised innovations at two consecutive
    epochs (first component of each, whitened by its S); see ``correlation_test``."""
    return correlation_test(nu_a[:, 0] / np.sqrt(S_a[:, 0, 0]), nu_b[:, 0] / np.sqrt(S_b[:, 0, 0]),
                            level, phase, statistic)


def correlation_test(a, b, level, phase, statistic="whiteness"):
    """The sample correlation over N runs of two normalised innovations a, b (N,) of
    different epochs, about a known zero mean; value r, band from t(N - 1)."""
    from scipy import stats
    N = len(a)
    r = float(np.sum(a * b) / np.sqrt(np.sum(a * a) * np.sum(b * b)))  # zero-mean under H0
    # with known zero means: sqrt(N - 1) r / sqrt(1 - r^2) ~ t(N - 1)
    low, high, p = _two_sided(stats.t, N - 1, np.sqrt(N - 1) * r / np.sqrt(max(1e-300, 1 - r * r)),
                              level)

    def back(x):  # the band on t mapped back to r
        return x / np.sqrt(N - 1 + x * x)
    return Test(phase, statistic, r, float(back(low)), float(back(high)), p, N)


def coverage_test(e, P, c, level, phase):
    """Share of the whitened components within +-c sigma against erf(c / sqrt 2), binomial."""
    from scipy import special, stats
    L = np.linalg.cholesky(np.broadcast_to(P, e.shape + e.shape[-1:]))
    w = np.linalg.solve(L, e[..., None])[..., 0]
    n = w.size
    inside = int(np.sum(np.abs(w) <= c))
    q = float(special.erf(c / np.sqrt(2.0)))
    b = stats.binom
    low, high = b.ppf(level / 2, n, q), b.isf(level / 2, n, q)
    p = float(min(1.0, 2.0 * min(b.cdf(inside, n, q), b.sf(inside - 1, n, q))))
    return Test(phase, f"coverage {c:g} sigma", inside / n, float(low) / n, float(high) / n, p, len(e))


def epoch_band(dof, runs, level=0.01):
    """(low, high): the two-sided band of a mean over ``runs`` runs of chi^2(dof) values at
    one epoch (an ANEES or ANIS time series drawn for the eye; the verdict is ``verdict``'s)."""
    from scipy import stats
    d = stats.chi2(dof * runs)
    return float(d.ppf(level / 2) / runs), float(d.isf(level / 2) / runs)


def to_metres(P_flat, lat, h):
    """(N, m, k, k): a filter's covariance of the judged states (N, m, k * k), their first two
    dlat, dlon [rad] (``errormodel.judged_states``), with those two in metres at the true
    latitude lat (m,) [rad] and height h [m]."""
    k = int(round(np.sqrt(P_flat.shape[-1])))
    P = np.asarray(P_flat).reshape(P_flat.shape[:2] + (k, k))
    R_N, R_E = earth.radii(lat)
    d = np.ones((len(lat), k))
    d[:, 0], d[:, 1] = R_N + h, (R_E + h) * np.cos(lat)
    return P * d[None, :, :, None] * d[None, :, None, :]


def verdict(tests, alpha):
    """{"pass", "alpha", "tests"}: the study passes when every test passes at its Sidak level."""
    return {"pass": all(t.passed for t in tests), "alpha": alpha,
            "tests": [t.as_dict() for t in tests]}
