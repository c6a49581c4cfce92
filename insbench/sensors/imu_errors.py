"""IMU error model: specification, per-run realisation, and corruption of increments.

Model, per sensor triad (gyro: x = dtheta [rad], accel: x = dv [m/s]), for the
sample interval [t_k, t_k + dt]:

    x_meas = (I + S + M) x_true + b dt + (m_k + m_k+1)/2 dt + N sqrt(dt) w_k   (then quantised)

* ``b``  random-constant bias, drawn once per run, N(0, sigma_b^2) per axis;
* ``S``  diagonal scale-factor error, N(0, sigma_s^2) per axis;
* ``M``  misalignment / non-orthogonality: the six off-diagonal elements of a
  small-angle matrix, each N(0, sigma_m^2);
* ``N``  random-walk coefficient (ARW or VRW), IEEE Std 952 convention (see
  ``insbench.units``): the white rate noise has two-sided PSD N^2, so the
  noise increment has variance N^2 dt; ``w_k`` are independent N(0, 1);
* ``m``  first-order Gauss-Markov bias instability with standard deviation
  sigma_gm and correlation time tau, discretised exactly,
  m_k+1 = exp(-dt/tau) m_k + sigma_gm sqrt(1 - exp(-2 dt/tau)) w'_k,
  started from its stationary distribution;
* quantisation to a quantum q with the residual carried from sample to sample
  (as an RLG pulse counter does), so quantisation error does not accumulate.

Random numbers come from one ``numpy.random.Generator`` per Monte-Carlo run,
in a fixed order (constants at draw time, then per sample: 3 gyro noise, 3
accel noise, 3 gyro GM, 3 accel GM, only for the terms that are present), so a
run's numbers do not depend on chunk size, batch size or worker count.
"""

from dataclasses import dataclass, field, fields

import numpy as np
from numba import njit

from insbench import units
from insbench.truth.gravity import GravityField

#: layout of the per-run corruption state
N_ERR_STATE = 12  # 0-2 gyro GM, 3-5 accel GM, 6-8 gyro quantisation residual, 9-11 accel residual


@dataclass(frozen=True, eq=False)
class SensorSpec:
    """Error specification of one sensor triad, in SI (see module docstring).

    Each sigma may be given as a scalar (the same on every axis) or per axis; it is held
    per axis from construction on: ``bias``, ``noise``, ``gm_sigma``, ``scale_factor`` as
    (3,) arrays (x, y, z), ``misalignment`` as (6,) in ``OFFDIAG`` order (read-only).
    Two specs are equal when every value is.
    gyro: bias [rad/s], noise [rad/sqrt(s)], gm_sigma [rad/s], quantum [rad];
    accel: bias [m/s^2], noise [m/s/sqrt(s)], gm_sigma [m/s^2], quantum [m/s].
    scale_factor [-], misalignment [rad], gm_tau [s].
    """
    bias: object = 0.0
    noise: object = 0.0
    gm_sigma: object = 0.0
    gm_tau: float = 3600.0
    scale_factor: object = 0.0
    misalignment: object = 0.0
    quantum: float = 0.0

    def __post_init__(self):
        for name, n in (("bias", 3), ("noise", 3), ("gm_sigma", 3), ("scale_factor", 3),
                        ("misalignment", 6)):
            object.__setattr__(self, name, _per_axis(getattr(self, name), n, name))

    def __eq__(self, other):
        if not isinstance(other, SensorSpec):
            return NotImplemented
        return all(np.array_equal(getattr(self, f.name), getattr(other, f.name)) for f in fields(self))

    __hash__ = None


def _per_axis(x, n, name):
    """x as n per-axis values (a scalar repeated), float, read-only."""
    a = np.asarray(x, dtype=float)
    if a.shape not in ((), (n,)):
        raise ValueError(f"{name}: expected a scalar or {n} values, got shape {a.shape}")
    a = np.broadcast_to(a, (n,)).copy()
    a.flags.writeable = False
    return a


@dataclass(frozen=True)
class ImuSpec:
    """The error specification of what the INS senses: its gyros' and accelerometers'
    errors, and the gravity field's residual (``truth.gravity.GravityField``: the true
    gravity less the INS's model of it, which the INS cannot tell from an accelerometer
    error).  The field rides with the IMU's errors because every consumer of the one needs
    the other in the same place: the error state's layout, its dynamics and noise, the
    per-run draws, the budget's sources and the spec solver's terms."""
    gyro: SensorSpec = field(default_factory=SensorSpec)
    accel: SensorSpec = field(default_factory=SensorSpec)
    gravity: GravityField = field(default_factory=GravityField)

    @classmethod
    def from_field_units(cls, gyro_bias_dph=0.0, arw_dpsh=0.0, gyro_gm_dph=0.0, gyro_gm_tau_s=3600.0,
                         gyro_sf_ppm=0.0, gyro_misalignment_arcsec=0.0, gyro_quantum_arcsec=0.0,
                         accel_bias_ug=0.0, vrw_ug_rthz=0.0, accel_gm_ug=0.0, accel_gm_tau_s=3600.0,
                         accel_sf_ppm=0.0, accel_misalignment_arcsec=0.0, accel_quantum_mps=0.0):
        """The specification in the field's units (deg/h, deg/sqrt(h), ug, ug/sqrt(Hz), ppm, arcsec)."""
        a = np.asarray
        return cls(
            gyro=SensorSpec(a(gyro_bias_dph) * units.DPH, a(arw_dpsh) * units.DPSH,
                            a(gyro_gm_dph) * units.DPH, float(gyro_gm_tau_s),
                            a(gyro_sf_ppm) * units.PPM, a(gyro_misalignment_arcsec) * units.ARCSEC,
                            float(gyro_quantum_arcsec) * units.ARCSEC),
            accel=SensorSpec(a(accel_bias_ug) * units.UG, a(vrw_ug_rthz) * units.UG_PER_RTHZ,
                             a(accel_gm_ug) * units.UG, float(accel_gm_tau_s),
                             a(accel_sf_ppm) * units.PPM, a(accel_misalignment_arcsec) * units.ARCSEC,
                             float(accel_quantum_mps)))


@dataclass
class ImuErrors:
    """A realisation of the IMU errors for a batch of runs (SI).

    K_g, K_a: (runs, 3, 3) = I + S + M; b_g, b_a: (runs, 3) biases;
    noise_g, noise_a, gm_sigma_g, gm_sigma_a: (3,) shared coefficients;
    gm_tau_g, gm_tau_a [s]; quantum_g, quantum_a; gm0: (runs, 6) initial GM states.
    """
    K_g: np.ndarray
    b_g: np.ndarray
    K_a: np.ndarray
    b_a: np.ndarray
    noise_g: np.ndarray
    noise_a: np.ndarray
    gm_sigma_g: np.ndarray
    gm_sigma_a: np.ndarray
    gm_tau_g: float = 3600.0
    gm_tau_a: float = 3600.0
    quantum_g: float = 0.0
    quantum_a: float = 0.0
    gm0: np.ndarray = None

    @property
    def runs(self):
        return self.b_g.shape[0]

    @classmethod
    def fixed(cls, runs=1, b_g=0.0, b_a=0.0, K_g=None, K_a=None, spec: ImuSpec = None):
        """Deterministic constants (biases, K matrices) with the noise terms of ``spec``."""
        spec = spec or ImuSpec()
        eye = np.broadcast_to(np.eye(3), (runs, 3, 3))
        return cls(
            K_g=np.array(np.broadcast_to(eye if K_g is None else K_g, (runs, 3, 3))),
            b_g=np.array(np.broadcast_to(b_g, (runs, 3)), dtype=float),
            K_a=np.array(np.broadcast_to(eye if K_a is None else K_a, (runs, 3, 3))),
            b_a=np.array(np.broadcast_to(b_a, (runs, 3)), dtype=float),
            **_noise_terms(spec), gm0=np.zeros((runs, 6)))

    @property
    def is_perfect(self):
        return (not np.any(self.b_g) and not np.any(self.b_a)
                and np.all(self.K_g == np.eye(3)) and np.all(self.K_a == np.eye(3))
                and not np.any(self.noise_g) and not np.any(self.noise_a)
                and not np.any(self.gm_sigma_g) and not np.any(self.gm_sigma_a)
                and self.quantum_g == 0.0 and self.quantum_a == 0.0)


def _noise_terms(spec):
    return dict(noise_g=spec.gyro.noise.copy(), noise_a=spec.accel.noise.copy(),
                gm_sigma_g=spec.gyro.gm_sigma.copy(), gm_sigma_a=spec.accel.gm_sigma.copy(),
                gm_tau_g=float(spec.gyro.gm_tau), gm_tau_a=float(spec.accel.gm_tau),
                quantum_g=float(spec.gyro.quantum), quantum_a=float(spec.accel.quantum))


OFFDIAG = ((0, 1), (0, 2), (1, 0), (1, 2), (2, 0), (2, 1))


def _draw_K(rng, sf_sigma, mis_sigma):
    K = np.eye(3) + np.diag(rng.standard_normal(3) * sf_sigma)
    m = rng.standard_normal(6) * mis_sigma
    for (i, j), x in zip(OFFDIAG, m):
        K[i, j] += x
    return K


def draw(spec: ImuSpec, rngs):
    """Draw the random constants of ``spec`` for each run's generator in ``rngs``."""
    g, a = spec.gyro, spec.accel
    K_g, b_g, K_a, b_a, gm0 = [], [], [], [], []
    for rng in rngs:
        b_g.append(rng.standard_normal(3) * g.bias)
        b_a.append(rng.standard_normal(3) * a.bias)
        K_g.append(_draw_K(rng, g.scale_factor, g.misalignment))
        K_a.append(_draw_K(rng, a.scale_factor, a.misalignment))
        gm0.append(rng.standard_normal(6) * np.concatenate([g.gm_sigma, a.gm_sigma]))
    return ImuErrors(K_g=np.array(K_g), b_g=np.array(b_g), K_a=np.array(K_a), b_a=np.array(b_a),
                     **_noise_terms(spec), gm0=np.array(gm0))


def initial_state(errors: ImuErrors, run):
    """Per-run corruption state (GM states from the draw, zero quantisation residuals)."""
    s = np.zeros(N_ERR_STATE)
    s[:6] = errors.gm0[run]
    return s


def kernel_args(errors: ImuErrors, run, dt):
    """Flat arrays for ``corrupt_chunk``: (K (2,3,3), b (2,3), coef (2,5,3)) for one run.

    coef rows: noise*sqrt(dt), GM phi, GM drive sigma, quantum, GM (on/off).
    """
    K = np.stack([errors.K_g[run], errors.K_a[run]])
    b = np.stack([errors.b_g[run], errors.b_a[run]]) * dt
    coef = np.zeros((2, 5, 3))
    for s, (noise, gm_s, tau, q) in enumerate(
            [(errors.noise_g, errors.gm_sigma_g, errors.gm_tau_g, errors.quantum_g),
             (errors.noise_a, errors.gm_sigma_a, errors.gm_tau_a, errors.quantum_a)]):
        phi = np.exp(-dt / tau)
        coef[s, 0] = noise * np.sqrt(dt)
        coef[s, 1] = phi
        coef[s, 2] = gm_s * np.sqrt(1.0 - phi * phi)
        coef[s, 3] = q
        coef[s, 4] = gm_s != 0.0
    return K, b, coef


@njit(cache=True, nogil=True)
def corrupt_chunk(dtheta, dv, dt, K, b, coef, state, rng, out_dtheta, out_dv):
    """Corrupt n true increments with one run's errors; state updated in place.

    dtheta, dv, out_*: (n, 3); K, b, coef from ``kernel_args``; rng: the run's Generator.
    """
    n = dtheta.shape[0]
    noise = coef[0, 0, 0] != 0 or coef[0, 0, 1] != 0 or coef[0, 0, 2] != 0 or \
        coef[1, 0, 0] != 0 or coef[1, 0, 1] != 0 or coef[1, 0, 2] != 0
    gm = coef[0, 4, 0] + coef[0, 4, 1] + coef[0, 4, 2] + coef[1, 4, 0] + coef[1, 4, 1] + coef[1, 4, 2] > 0
    quant = coef[0, 3, 0] > 0 or coef[1, 3, 0] > 0
    w = np.zeros(6)
    for k in range(n):
        if noise:
            for i in range(6):
                w[i] = rng.standard_normal()
        for s in range(2):
            src = dtheta if s == 0 else dv
            dst = out_dtheta if s == 0 else out_dv
            x0, x1, x2 = src[k, 0], src[k, 1], src[k, 2]
            for i in range(3):
                y = K[s, i, 0] * x0 + K[s, i, 1] * x1 + K[s, i, 2] * x2 + b[s, i]
                if noise:
                    y += coef[s, 0, i] * w[3 * s + i]
                dst[k, i] = y
        if gm:
            for s in range(2):
                dst = out_dtheta if s == 0 else out_dv
                for i in range(3):
                    if coef[s, 4, i] != 0.0:
                        m0 = state[3 * s + i]
                        m1 = coef[s, 1, i] * m0 + coef[s, 2, i] * rng.standard_normal()
                        dst[k, i] += 0.5 * (m0 + m1) * dt
                        state[3 * s + i] = m1
        if quant:
            for s in range(2):
                q = coef[s, 3, 0]
                if q > 0.0:
                    dst = out_dtheta if s == 0 else out_dv
                    for i in range(3):
                        r = state[6 + 3 * s + i] + dst[k, i]
                        y = np.floor(r / q + 0.5) * q
                        state[6 + 3 * s + i] = r - y
                        dst[k, i] = y


def corrupt(dtheta, dv, dt, errors: ImuErrors, run, rng, state=None):
    """Measured increments of one run (convenience wrapper; returns new arrays and the state)."""
    state = initial_state(errors, run) if state is None else state
    out_t = np.empty_like(dtheta)
    out_v = np.empty_like(dv)
    corrupt_chunk(np.ascontiguousarray(dtheta), np.ascontiguousarray(dv), dt,
                  *kernel_args(errors, run, dt), state, rng, out_t, out_v)
    return out_t, out_v, state
