"""Navigation performance metrics: the paper's TRMS, radial error, CEP50 and 2-D radial bounds.

TRMS (the paper's eq 32) of errors sampled at t_1 .. t_n (the start epoch t_0 = 0
excluded) is the root of the mean over the samples of the squared radial
horizontal error,

    TRMS(t_n) = sqrt( (E_1^2 + ... + E_n^2) / n ),   E_i^2 = dN(t_i)^2 + dE(t_i)^2.

For a covariance history the expected value replaces E_i^2:
E[E_i^2] = sigma_N^2(t_i) + sigma_E^2(t_i).  For a Monte-Carlo batch the
ensemble TRMS is the root of the mean of the per-run squared TRMS, which estimates
the same quantity.  All functions take metres and the sample axis last.
"""

import numpy as np


def radial(north, east):
    """Horizontal radial error sqrt(dN^2 + dE^2) [m]."""
    return np.hypot(north, east)


def trms_curve_ms(ms):
    """TRMS against the sample index from mean squares ms (..., n+1) whose first sample is t_0.

    Returns (..., n+1): element i is TRMS(t_i) (element 0, no samples yet, is 0).
    """
    ms = np.asarray(ms, dtype=float)
    n = np.arange(1, ms.shape[-1])
    out = np.zeros_like(ms)
    out[..., 1:] = np.sqrt(np.cumsum(ms[..., 1:], axis=-1) / n)
    return out


def trms_curve(north, east):
    """TRMS(t_i) of sampled errors (..., n+1) (first sample at t_0, excluded from the mean)."""
    return trms_curve_ms(np.square(north) + np.square(east))


def trms(north, east):
    """TRMS at the last sample (eq 32) [m]."""
    return trms_curve(north, east)[..., -1]


def ensemble_trms(north, east):
    """Monte-Carlo TRMS: root mean over runs (axis 0) of each run's squared TRMS [m]."""
    return float(np.sqrt(np.mean(np.square(trms(north, east)))))


def covariance_trms_curve(var_north, var_east):
    """TRMS(t_i) of a covariance history (variances (..., n+1) [m^2])."""
    return trms_curve_ms(np.asarray(var_north) + np.asarray(var_east))


#: eigen-sigma ratio s1/s2 below which the 2-D bound is the line's (relative error ~1e-6)
THIN = 1e-3


def radial_bound(P_ne, p):
    """Radius [m] that holds probability ``p`` of a zero-mean 2-D Gaussian with covariance
    P_ne (2, 2) (or its leading 2x2 block): the 2-D bound, not k x the RMS.

    Exact: with eigen-sigmas s1 <= s2, P(r < c) = 1/(2 pi s1 s2) int_0^{2 pi}
    (1 - exp(-a c^2/2)) / a dtheta, a = cos^2/s1^2 + sin^2/s2^2 (polar integral of
    the density), solved for p.  A circular error gives sqrt(-2 ln(1 - p)) sigma (Rayleigh);
    a line (s1 = 0) the two-sided normal quantile times s2.
    """
    from scipy.stats import norm
    lam = np.linalg.eigvalsh(np.asarray(P_ne, dtype=float)[:2, :2])
    s1, s2 = np.sqrt(np.clip(lam, 0.0, None))
    if s2 == 0.0:
        return 0.0
    if s1 < THIN * s2:  # a line: the p-quantile of |x| for x ~ N(0, s2^2), off by O((s1/s2)^2)
        return float(norm.ppf(0.5 + 0.5 * p)) * s2
    # periodic integrand: the midpoint rule converges geometrically, at a rate set by the
    # width s1/s2 of its peak; 64 points across the peak keep it at machine precision
    n = max(512, int(64 * s2 / s1))
    theta = (np.arange(n) + 0.5) * (2 * np.pi / n)
    a = np.cos(theta) ** 2 / s1**2 + np.sin(theta) ** 2 / s2**2

    def prob(c):
        return np.mean((1.0 - np.exp(-0.5 * a * c * c)) / a) / (s1 * s2) - p

    # the circle of radius s2 holds more than the ellipse's line bound needs
    hi = max(float(norm.ppf(0.5 + 0.5 * p)), float(np.sqrt(-2.0 * np.log1p(-p)))) * s2 * 1.01
    from scipy.optimize import brentq  # here: scipy.optimize costs 0.5 s of a process's start
    return brentq(prob, 0.0, hi, xtol=1e-12 * s2)


def radial_bound_history(P_ne, p):
    """``radial_bound`` at every epoch of P_ne (N, >=2, >=2) [m]: (N,)."""
    return np.array([radial_bound(P, p) for P in np.asarray(P_ne)])


def cep50(P_ne):
    """Radius [m] that holds 50 % of a zero-mean 2-D Gaussian with covariance P_ne (2, 2):
    ``radial_bound(P_ne, 0.5)``.  A circular error gives sqrt(2 ln 2) sigma."""
    return radial_bound(P_ne, 0.5)


def cep50_samples(north, east, axis=0):
    """Sample CEP50: the median radial error across ``axis`` (the runs) [m]."""
    return np.median(radial(north, east), axis=axis)
