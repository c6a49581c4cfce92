"""The paper's closed-form TRMS performance indices, corrected, and its spec solver.

Stationary INS, every axis with the same gyro bias dw [rad/s], accelerometer bias
df [m/s^2] and angle-random-walk PSD Q [rad^2/s] (Q = ARW^2), latitude L, TRMS
horizon T [s]; R the Earth radius (here the Gaussian mean radius at L),
w_s = sqrt(g/R), Omega the Earth rate.  The indices are the root sum of squares
of the per-source TRMS of Table 3 (time means of the squared closed forms of
Table 2 over whole Earth periods, Schuler terms averaged):

* eq (51), biases only:
  sqrt( dw^2 R^2 ((2 + 2 sin^2 L)/Omega^2 + T^2 cos^2 L / 3) + 3 df^2 / w_s^4 )
* eq (48), biases plus independent self-alignment attitude errors (tilt df/g,
  heading dw/(Omega cos L)):
  sqrt( dw^2 R^2 ((5 + 7 sin^2 L)/(2 Omega^2) + T^2 cos^2 L / 3)
        + df^2 / w_s^4 (3 sin^4 L - 2 sin^2 L + 11)/2 )
* eq (58), angle random walk alone: 3 sqrt(Q) R sqrt(T/6) = R sqrt(3 Q T / 2).

Misprints of the printed paper (derivations and evidence in ``docs/error-model.md``;
each is checked against ``insbench.estimation.covariance`` in ``tests/estimation/test_covariance.py``):

* eq (51) prints the accelerometer term as (3/2) df^2/w_s^4: that is one axis of
  eqs (49)-(50); both axes give 3 df^2/w_s^4.  ``eq51_as_printed`` keeps the
  printed form.
* eq (46) prints df^2 R^2/g^2 (sin^2 L / 2 + 2); the sum of eqs (40)-(41) is
  (sin^2 L / 2 + 1), which is also what eq (48) needs.  Eq (48) as printed is right.
* eqs (52)-(57) print sqrt(m T) for each axis; the time mean of a variance growing as
  m Q t is m Q T / 2, so each is sqrt(2) too large; eq (58) (sum of the m's = 3, time
  mean) is right.
"""

import numpy as np

from insbench import earth, units
from insbench.earth import OMEGA_IE


def _constants(lat, h=0.0):
    R_N, R_E = earth.radii(lat)
    R = np.sqrt((R_N + h) * (R_E + h))
    g = earth.gravity(lat, h)
    return R, g, g / R  # R, g, w_s^2


def eq51(gyro_bias, accel_bias, lat, T, printed=False):
    """TRMS [m] from biases alone (eq 51); gyro_bias [rad/s], accel_bias [m/s^2], T [s]."""
    R, g, ws2 = _constants(lat)
    s2, c2 = np.sin(lat) ** 2, np.cos(lat) ** 2
    accel = (1.5 if printed else 3.0) * accel_bias**2 / ws2**2
    return np.sqrt(gyro_bias**2 * R**2 * ((2 + 2 * s2) / OMEGA_IE**2 + T**2 * c2 / 3) + accel)


def eq48(gyro_bias, accel_bias, lat, T):
    """TRMS [m] from biases and independent self-alignment attitude errors (eq 48)."""
    R, g, ws2 = _constants(lat)
    s2, c2 = np.sin(lat) ** 2, np.cos(lat) ** 2
    return np.sqrt(gyro_bias**2 * R**2 * ((5 + 7 * s2) / (2 * OMEGA_IE**2) + T**2 * c2 / 3)
                   + accel_bias**2 / ws2**2 * (3 * s2**2 - 2 * s2 + 11) / 2)


def eq58(arw, lat, T):
    """TRMS [m] from angle random walk ``arw`` [rad/sqrt(s)] alone (eq 58): 3 sqrt(Q) R sqrt(T/6)."""
    R, _, _ = _constants(lat)
    return 3.0 * arw * R * np.sqrt(T / 6.0)


def short_time_arw_sigma(arw, lat, t):
    """1-sigma position error [m] of angle random walk for t << Schuler period: g sqrt(Q) t^(5/2)/sqrt(20).

    (The paper prints t^(5/2) g sqrt(Q) / 20.)
    """
    return earth.gravity(lat, 0.0) * arw * t**2.5 / np.sqrt(20.0)


def rss(*xs):
    return np.sqrt(sum(np.square(x) for x in xs))


#: the combinations the spec solver offers; "48+58" reproduces the paper's 0.0011 / 0.00105
METHODS = {
    "48+58": lambda dw, df, q, lat, T: rss(eq48(dw, df, lat, T), eq58(q, lat, T)),
    "51+58": lambda dw, df, q, lat, T: rss(eq51(dw, df, lat, T), eq58(q, lat, T)),
    "51p+58": lambda dw, df, q, lat, T: rss(eq51(dw, df, lat, T, printed=True), eq58(q, lat, T)),
}


def _same_on_every_axis(x, what):
    if not np.all(x == x[0]):
        raise ValueError(f"the closed-form indices need the same {what} on every axis, got {x}")
    return float(x[0])


def combined_trms(spec, lat, T, method="48+58"):
    """A combined index of ``METHODS`` [m] of an ``ImuSpec``; the default, eq (48) RSS eq (58),
    is the paper's section-4 index.

    spec: its gyro bias [rad/s], gyro noise (ARW) [rad/sqrt(s)] and accelerometer bias
    [m/s^2], the same on every axis (ValueError otherwise); lat [rad]; T [s] (scalar or
    array).  The other error terms of the spec are outside the closed forms.
    """
    return METHODS[method](_same_on_every_axis(spec.gyro.bias, "gyro bias"),
                           _same_on_every_axis(spec.accel.bias, "accelerometer bias"),
                           _same_on_every_axis(spec.gyro.noise, "gyro noise"), lat, T)


def indices(spec, lat, T):
    """All indices [nmi] of an ``ImuSpec`` (its gyro bias, ARW and accelerometer bias, the
    same on every axis) at lat [rad] over T [s], as a dict (the keys of ``insbench index
    --json``)."""
    gyro_bias = _same_on_every_axis(spec.gyro.bias, "gyro bias")
    accel_bias = _same_on_every_axis(spec.accel.bias, "accelerometer bias")
    arw = _same_on_every_axis(spec.gyro.noise, "gyro noise")
    nmi = units.NMI
    out = {
        "eq48_nmi": eq48(gyro_bias, accel_bias, lat, T) / nmi,
        "eq51_nmi": eq51(gyro_bias, accel_bias, lat, T) / nmi,
        "eq51_nmi_as_printed": eq51(gyro_bias, accel_bias, lat, T, printed=True) / nmi,
        "eq58_nmi": eq58(arw, lat, T) / nmi,
    }
    out["eq48_rss_eq58_nmi"] = rss(out["eq48_nmi"], out["eq58_nmi"])
    out["eq51_rss_eq58_nmi"] = rss(out["eq51_nmi"], out["eq58_nmi"])
    out["eq51_rss_eq58_nmi_as_printed"] = rss(out["eq51_nmi_as_printed"], out["eq58_nmi"])
    return {k: float(v) for k, v in out.items()}


def solve_spec(target, accel_bias, lat, T, method="48+58"):
    """Section 4: the gyro bias [rad/s] = ARW [rad/sqrt(s)] (same number in deg/h and
    deg/sqrt(h)) that makes the combined index equal ``target`` [m].

    Returns (gyro_bias [rad/s], arw [rad/sqrt(s)]).
    """
    f = METHODS[method]

    def excess(x_dph):
        return f(x_dph * units.DPH, accel_bias, x_dph * units.DPSH, lat, T) - target

    if excess(0.0) >= 0:
        raise ValueError(f"the accelerometer bias alone already exceeds the target of {target:.1f} m")
    hi = 1e-3
    while excess(hi) < 0:
        hi *= 2.0
    from scipy.optimize import brentq  # here: scipy.optimize costs 0.5 s of a process's start
    x = brentq(excess, 0.0, hi, xtol=1e-15, rtol=1e-12)
    return x * units.DPH, x * units.DPSH
