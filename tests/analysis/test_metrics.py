"""TRMS (eq 32) against the paper's closed forms (eqs 34, 37, 39); CEP50; nmi."""

import numpy as np
import pytest

from insbench import units as u
from insbench.analysis import metrics


def _samples(T=86400.0, n=86400):
    return np.arange(n + 1) * (T / n)  # t_0 = 0 excluded from the mean by the metric


def test_trms_of_a_sinusoid_is_its_rms():
    """eq (34): A sin(w t) over whole periods -> A / sqrt(2)."""
    t = _samples()
    A, w = 900.0, 2 * np.pi / 5064.0  # Schuler period, 86400 s is 17.06 periods
    got = metrics.trms(A * np.sin(w * t), 0 * t)
    # the incomplete last period leaves a relative error of at most 1/(4 pi * 17) ~ 0.5 %
    assert got == pytest.approx(A / np.sqrt(2), rel=0.005)


def test_trms_of_a_ramp():
    """eq (36)-(37): A t -> A T sqrt((n+1)(2n+1)/(6 n^2)) -> A T / sqrt(3)."""
    n, T, A = 1000, 3600.0, 0.02
    t = _samples(T, n)
    got = metrics.trms(0 * t, A * t)
    assert got == pytest.approx(A * T * np.sqrt((n + 1) * (2 * n + 1) / (6 * n**2)), rel=1e-12)
    assert got == pytest.approx(A * T / np.sqrt(3), rel=2e-3)


def test_trms_of_a_modulated_sinusoid():
    """eq (39): A sin(w_s t) sin(Omega sin L t) -> A / 2 over whole Foucault periods."""
    foucault = 2 * np.pi / (7.292115e-5 * np.sin(36 * u.DEG))
    T = 3 * foucault
    t = _samples(T, 200_000)
    y = 700.0 * np.sin(2 * np.pi / 5064.0 * t) * np.sin(2 * np.pi / foucault * t)
    assert metrics.trms(y, 0 * t) == pytest.approx(350.0, rel=2e-3)


def test_trms_curve_and_ensemble():
    rng = np.random.default_rng(3)
    north, east = rng.standard_normal((2, 50, 101))
    curve = metrics.trms_curve(north, east)
    assert curve.shape == (50, 101) and np.all(curve[:, 0] == 0)
    i = 37
    np.testing.assert_allclose(curve[:, i], np.sqrt(np.mean(north[:, 1:i + 1] ** 2
                                                            + east[:, 1:i + 1] ** 2, axis=1)))
    assert metrics.ensemble_trms(north, east) == pytest.approx(np.sqrt(np.mean(curve[:, -1] ** 2)))
    var = np.full(101, 2.0)
    assert metrics.covariance_trms_curve(var, var)[-1] == pytest.approx(2.0)


def test_cep50_circular_closed_form():
    """Rayleigh: CEP50 = sigma sqrt(2 ln 2) = 1.17741 sigma."""
    assert metrics.cep50(np.eye(2) * 9.0) == pytest.approx(3 * np.sqrt(2 * np.log(2)), rel=1e-10)


def test_cep50_elliptic_against_samples():
    """Sample median of 200 000 draws: its standard error is 1/(2 f(m) sqrt(n)) with f the
    radial density at the median; 5 standard errors allowed."""
    P = np.array([[4.0e4, 1.5e4], [1.5e4, 1.0e4]])
    c = metrics.cep50(P)
    rng = np.random.default_rng(42)
    n = 200_000
    x = rng.multivariate_normal([0, 0], P, size=n)
    r = np.hypot(x[:, 0], x[:, 1])
    h = 0.01 * c  # density at the median from a central difference of the exact CDF
    prob = np.mean((r > c - h) & (r < c + h)) / (2 * h)
    se = 1.0 / (2 * prob * np.sqrt(n))
    assert abs(np.median(r) - c) < 5 * se
    assert metrics.cep50_samples(x[:, 0], x[:, 1]) == pytest.approx(np.median(r))


def test_cep50_degenerate_line():
    assert metrics.cep50(np.diag([0.0, 4.0])) == pytest.approx(2 * 0.6744897501960817)


@pytest.mark.parametrize("p", [0.5, 0.95, 0.99])
def test_radial_bound_circular_is_rayleigh(p):
    """A circular error: P(r < c) = 1 - exp(-c^2 / 2 sigma^2), so c = sigma sqrt(-2 ln(1 - p))."""
    assert metrics.radial_bound(np.eye(2) * 4.0, p) == pytest.approx(2 * np.sqrt(-2 * np.log(1 - p)), rel=1e-10)


def test_radial_bound_tends_to_the_line_bound():
    """s1 -> 0: the two-sided normal quantile 1.959964 s2 (the 95 % bound of |x|), reached
    continuously from a thin ellipse."""
    line = metrics.radial_bound(np.diag([0.0, 1.0]), 0.95)
    assert line == pytest.approx(1.959963984540054)
    assert metrics.radial_bound(np.diag([1e-5, 1.0]), 0.95) == pytest.approx(line, rel=1e-4)


def test_radial_bound_95_elliptic_against_samples():
    """Fraction of 200 000 draws inside the 95 % bound: binomial standard error
    sqrt(p (1 - p) / n) = 4.9e-4; 5 standard errors allowed.  The bound is not 2 x the RMS
    radial (a 2-D error): for this ellipse that would hold a different fraction."""
    P = np.array([[4.0e4, 1.5e4], [1.5e4, 1.0e4]])
    c = metrics.radial_bound(P, 0.95)
    x = np.random.default_rng(7).multivariate_normal([0, 0], P, size=200_000)
    inside = np.mean(np.hypot(x[:, 0], x[:, 1]) < c)
    assert abs(inside - 0.95) < 5 * np.sqrt(0.95 * 0.05 / len(x))
    hist = metrics.radial_bound_history(np.stack([P, 4 * P]), 0.95)
    np.testing.assert_allclose(hist, [c, 2 * c], rtol=1e-9)
