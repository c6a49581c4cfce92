"""The gravity field along the ship's track: deflection of the vertical and gravity anomaly.

The true gravity is normal gravity (WGS-84, ``earth.gravity``) plus the disturbance
delta_g_n = (-gamma xi, -gamma eta, Delta_g) in NED [m/s^2], with gamma normal gravity:

* ``xi`` the north-south deflection of the vertical [rad], positive when the plumb line
  points south of the ellipsoid's normal (the astronomic zenith north of the geodetic one);
* ``eta`` the east-west deflection [rad], positive when the plumb line points west of the
  normal (the astronomic zenith east);
* ``Delta_g`` the gravity anomaly [m/s^2], positive when gravity is stronger (down).

An INS that uses normal gravity (or a model of the field) makes the error
d_g = g_model - g_true = -(the residual disturbance) in its velocity equation: a deflection
acts exactly as a horizontal accelerometer error -gamma xi resolved in n (10 arcsec: 48.5 ug).
The true IMU senses f_b = C_bn^T (a - g_normal - delta_g): its increments get
-int C_bn^T delta_g dt over each sample (``AlongTrack.increments``).  A compensated INS adds
its model to normal gravity; to first order in the (small) disturbance this is the same as
the increments carrying the residual, true field minus model, which is what insbench applies
(the difference is the attitude error times the model, 1e-4 of it).

Models of the field (one per scenario, ``GravityField``):

* constant: one disturbance everywhere (``constant``, (3,));
* a grid: the disturbance on a regular latitude/longitude grid, bilinear in between
  (``Grid``; the file format is ``read_grid``'s);
* third-order Gauss-Markov along the track (``GaussMarkov3``, after Jordan 1972): each
  component an independent stationary process in the distance travelled s with three
  equal real poles beta, the output of 1 / (p + beta)^3 driven by white noise, whose
  autocorrelation is

      R(d) = sigma^2 exp(-beta d) (1 + beta d + (beta d)^2 / 3).

  Its correlation distance D is the half-value distance, R(D) = sigma^2 / 2, so beta =
  ``X_HALF`` / D (X_HALF = 2.3303).  The ship sees it as a time process whose correlation
  time is distance over speed; stationary, it sees one constant value.  The components are
  taken independent (a self-consistent model would correlate the deflections with the
  anomaly's gradient; documented simplification).

A compensation: the INS knows ``1 - fraction`` of the field (``fraction`` the residual
fraction), or a grid of its own (``compensation``, subtracted from the true field).
"""

from dataclasses import dataclass
import hashlib

import numpy as np
import scipy.linalg
from numba import njit

from insbench import earth, units
from insbench.truth import trajectory as cols

#: the field's components in NED, by the names the budget gives their sources
COMPONENTS = ("dov north", "dov east", "anomaly")
#: states per component of the Gauss-Markov model: the value and its first two derivatives
#: in distance, scaled by 1 / beta and 1 / beta^2 (all three in m/s^2)
ORDER = 3
#: beta D of the third-order model's half-value distance D: exp(-x) (1 + x + x^2 / 3) = 1/2
X_HALF = 2.3302561921560176
#: nodes of the drawn process per correlation distance: the process is drawn exactly at the
#: nodes and interpolated between them (cubic Hermite on its value and slope, an error below
#: (beta ds)^4 / 384 = 2e-12 of sigma at 200 nodes)
NODES_PER_CORRELATION = 200
#: [s] the time grid on which the track (distance, latitude, longitude) is taken from the
#: trajectory, linear in between (at 20 kn a ship moves 10 m in 1 s)
TRACK_GRID_S = 1.0


def deflection_disturbance(xi, eta, anomaly, gamma):
    """delta_g_n (..., 3) [m/s^2] of deflections xi, eta [rad] and an anomaly [m/s^2] under
    normal gravity gamma [m/s^2] (the module's sign convention)."""
    return np.stack(np.broadcast_arrays(-gamma * np.asarray(xi, float), -gamma * np.asarray(eta, float),
                                        np.asarray(anomaly, float)), axis=-1)


# --------------------------------------------------------------- the Gauss-Markov model

@dataclass(frozen=True, eq=False)
class GaussMarkov3:
    """Third-order Gauss-Markov field along the track (module docstring).

    sigma (3,) [m/s^2]: each NED component's standard deviation; correlation_m [m]: the
    half-value distance D.
    """
    sigma: np.ndarray
    correlation_m: float

    def __post_init__(self):
        object.__setattr__(self, "sigma", np.array(self.sigma, dtype=float).reshape(3))

    def __eq__(self, other):
        return (isinstance(other, GaussMarkov3) and np.array_equal(self.sigma, other.sigma)
                and self.correlation_m == other.correlation_m)

    __hash__ = None

    @property
    def beta(self):
        """[1/m] the triple pole."""
        return X_HALF / self.correlation_m

    @property
    def A(self):
        """(3, 3) [per m]: dx/ds = A x + e3 w for the state x = (y, y' / beta, y" / beta^2)
        of one component (the derivatives scaled to y's units, so that the covariance is
        well conditioned): y"' = -beta^3 y - 3 beta^2 y' - 3 beta y" + noise."""
        return self.beta * np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [-1.0, -3.0, -3.0]])

    @property
    def unit_drive(self):
        """[per m] the white drive's PSD in distance (on x_3) that gives y a unit variance:
        the output variance of 1 / (p + beta)^3 under a drive of PSD q is 3 q / (16 beta^5),
        and x_3 takes the drive over beta^2, so q_3 = 16 beta / 3."""
        return 16.0 * self.beta / 3.0

    def unit_stationary(self):
        """(3, 3): the stationary covariance of (y, y', y'') for a unit variance of y (the
        Lyapunov equation A P + P A^T + q e3 e3^T = 0)."""
        Q = np.zeros((3, 3))
        Q[2, 2] = self.unit_drive
        return scipy.linalg.solve_continuous_lyapunov(self.A, -Q)

    def autocorrelation(self, d):
        """R(d) / sigma^2 at distances d [m] (module docstring)."""
        x = self.beta * np.abs(np.asarray(d, dtype=float))
        return np.exp(-x) * (1.0 + x + x * x / 3.0)

    def transition(self, ds):
        """(Phi (3, 3), Q_d (3, 3)) of one component over a distance ds [m], for a unit
        variance (exact: the Van Loan exponential)."""
        n = ORDER
        M = np.zeros((2 * n, 2 * n))
        M[:n, :n] = -self.A
        M[n - 1, 2 * n - 1] = self.unit_drive
        M[n:, n:] = self.A.T
        E = scipy.linalg.expm(M * ds)
        Phi = E[n:, n:].T
        Qd = Phi @ E[:n, n:]
        return Phi, 0.5 * (Qd + Qd.T)


# --------------------------------------------------------------- a grid of the field

class GridError(ValueError):
    """A grid file that cannot be read, or a track it does not cover (one line)."""


@dataclass(frozen=True, eq=False)
class Grid:
    """The disturbance on a regular grid: lat (m,), lon (k,) [rad] increasing, values
    (m, k, 3) delta_g_n [m/s^2]; bilinear in between (``at``).  ``sha256``: the file's."""
    lat: np.ndarray
    lon: np.ndarray
    values: np.ndarray
    source: str = ""
    sha256: str = ""

    def __eq__(self, other):
        return isinstance(other, Grid) and self.sha256 == other.sha256 and np.array_equal(
            self.values, other.values) and np.array_equal(self.lat, other.lat) and np.array_equal(self.lon, other.lon)

    __hash__ = None

    def covers(self, lat, lon):
        """(N,) bool: the points inside the grid."""
        return ((lat >= self.lat[0]) & (lat <= self.lat[-1])
                & (lon >= self.lon[0]) & (lon <= self.lon[-1]))

    def at(self, lat, lon):
        """delta_g_n (N, 3) at the points (lat, lon) [rad], bilinear."""
        lat, lon = np.atleast_1d(lat), np.atleast_1d(lon)
        i = np.clip(np.searchsorted(self.lat, lat, side="right") - 1, 0, len(self.lat) - 2)
        j = np.clip(np.searchsorted(self.lon, lon, side="right") - 1, 0, len(self.lon) - 2)
        u = ((lat - self.lat[i]) / (self.lat[i + 1] - self.lat[i]))[:, None]
        w = ((lon - self.lon[j]) / (self.lon[j + 1] - self.lon[j]))[:, None]
        V = self.values
        return ((1 - u) * (1 - w) * V[i, j] + u * (1 - w) * V[i + 1, j]
                + (1 - u) * w * V[i, j + 1] + u * w * V[i + 1, j + 1])


#: the grid file's columns, in this order, on its first line
GRID_COLUMNS = ("lat_deg", "lon_deg", "xi_arcsec", "eta_arcsec", "anomaly_mgal")
#: the largest deflection [arcsec] and anomaly [mGal] a grid may hold: the Earth's largest
#: are about 1 arcmin (over trenches) and 400 mGal; beyond, the file is in other units
MAX_GRID_DOV_ARCSEC, MAX_GRID_ANOMALY_MGAL = 120.0, 500.0


def read_grid(path, where="file"):
    """A ``Grid`` from a CSV file: a header line with ``GRID_COLUMNS``, then one line per
    node, every (latitude, longitude) pair of a regular grid exactly once (at least 2 x 2
    nodes, any order); deflections in arcsec (xi north-south, eta east-west, the module's
    signs), the anomaly in mGal.  Raises ``GridError`` (one line naming the file, ``where``,
    the line and what was expected).  A file read again (validation, conversion, the track
    check, each batch) is parsed once (``_PARSED``, by its path and content)."""
    try:
        raw = open(path, "rb").read()
    except OSError as e:
        raise GridError(f"{where}: cannot read {path}: {e.strerror or e}") from None
    key = (str(path), hashlib.sha256(raw).hexdigest())
    if key not in _PARSED:
        while len(_PARSED) >= _MAX_PARSED:
            _PARSED.pop(next(iter(_PARSED)))
        _PARSED[key] = _parse_grid(raw, path, where, key[1])
    return _PARSED[key]


#: grids parsed, by (path, sha256) (``read_grid``), at most ``_MAX_PARSED`` of them
_PARSED, _MAX_PARSED = {}, 8


def _parse_grid(raw, path, where, sha256):
    """The ``Grid`` of a file's bytes (``read_grid``'s format and refusals)."""
    try:
        lines = raw.decode("utf-8").splitlines()
    except UnicodeDecodeError:
        raise GridError(f"{where}: {path} is not a text (UTF-8) file") from None
    if not lines or tuple(c.strip() for c in lines[0].split(",")) != GRID_COLUMNS:
        raise GridError(f"{where}: {path} line 1: expected the header {','.join(GRID_COLUMNS)}")
    rows = []
    for n, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue
        cells = line.split(",")
        try:
            row = [float(c) for c in cells]
        except ValueError:
            row = None
        if row is None or len(row) != len(GRID_COLUMNS) or not np.all(np.isfinite(row)):
            raise GridError(f"{where}: {path} line {n}: expected {len(GRID_COLUMNS)} finite numbers "
                            f"({','.join(GRID_COLUMNS)})")
        lat, lon, xi, eta, dg = row
        if abs(lat) > earth.MAX_LAT_DEG or not -180.0 <= lon <= 360.0:
            raise GridError(f"{where}: {path} line {n}: latitude {lat:g} or longitude {lon:g} deg out of "
                            f"range (|lat| <= {earth.MAX_LAT_DEG:g}, lon in [-180, 360])")
        if max(abs(xi), abs(eta)) > MAX_GRID_DOV_ARCSEC or abs(dg) > MAX_GRID_ANOMALY_MGAL:
            raise GridError(f"{where}: {path} line {n}: a deflection beyond {MAX_GRID_DOV_ARCSEC:g} arcsec "
                            f"or an anomaly beyond {MAX_GRID_ANOMALY_MGAL:g} mGal (is it in arcsec and mGal?)")
        rows.append(row)
    a = np.array(rows, dtype=float).reshape(-1, len(GRID_COLUMNS))
    lats, lons = np.unique(a[:, 0]), np.unique(a[:, 1])
    if len(lats) < 2 or len(lons) < 2 or len(a) != len(lats) * len(lons):
        raise GridError(f"{where}: {path}: expected every pair of its {len(lats)} latitudes and {len(lons)} "
                        f"longitudes once (a regular grid of at least 2 x 2 nodes), got {len(a)} nodes")
    i, j = np.searchsorted(lats, a[:, 0]), np.searchsorted(lons, a[:, 1])
    seen = np.zeros((len(lats), len(lons)), dtype=bool)
    seen[i, j] = True
    if not seen.all():
        raise GridError(f"{where}: {path}: a (latitude, longitude) pair is given twice and another is "
                        f"missing: expected each node of the grid once")
    V = np.empty((len(lats), len(lons), 3))
    gamma = earth.gravity(a[:, 0] * units.DEG, 0.0)
    V[i, j] = deflection_disturbance(a[:, 2] * units.ARCSEC, a[:, 3] * units.ARCSEC,
                                     a[:, 4] * units.MGAL, gamma)
    return Grid(lats * units.DEG, lons * units.DEG, V, str(path), sha256)


# --------------------------------------------------------------- the field of a scenario

@dataclass(frozen=True, eq=False)
class GravityField:
    """The true field (``constant`` (3,) delta_g_n, ``grid``, ``random`` Gauss-Markov; any
    of them, usually one) and what the INS knows of it: ``fraction`` of the true field is
    left (the residual fraction) and a ``compensation`` grid is subtracted.  The default is
    no disturbance (normal gravity is the truth)."""
    constant: np.ndarray = None
    grid: Grid = None
    random: GaussMarkov3 = None
    fraction: float = 1.0
    compensation: Grid = None

    def __eq__(self, other):
        if not isinstance(other, GravityField):
            return NotImplemented
        same = (lambda a, b: (a is None) == (b is None) and (a is None or np.array_equal(a, b)))
        return (same(self.constant, other.constant) and self.grid == other.grid
                and self.random == other.random and self.fraction == other.fraction
                and self.compensation == other.compensation)

    __hash__ = None

    @property
    def has_random(self):
        """A random part the INS feels (a Gauss-Markov field not entirely compensated)."""
        return self.random is not None and self.fraction != 0.0 and bool(np.any(self.random.sigma))

    @property
    def has_deterministic(self):
        """A deterministic residual: a constant or a grid left in, or a compensation grid."""
        left = (self.constant is not None and np.any(self.constant)) or self.grid is not None
        return bool((left and self.fraction != 0.0) or self.compensation is not None)

    @property
    def is_null(self):
        return not (self.has_random or self.has_deterministic)

    def deterministic(self, lat, lon):
        """(N, 3) [m/s^2] the deterministic residual at (lat, lon) [rad]: the fraction of
        the constant and the grid left, less the compensation grid."""
        lat = np.atleast_1d(np.asarray(lat, dtype=float))
        lon = np.atleast_1d(np.asarray(lon, dtype=float))
        d = np.zeros(lat.shape + (3,))
        if self.constant is not None:
            d += self.fraction * np.asarray(self.constant, dtype=float)
        if self.grid is not None:
            d += self.fraction * self.grid.at(lat, lon)
        if self.compensation is not None:
            d -= self.compensation.at(lat, lon)
        return d

    def with_only(self, component=None, deterministic=False):
        """This field with one random component's sigma alone (``component`` 0, 1, 2) or its
        deterministic part alone: an error budget's source (the model's dynamics kept)."""
        if deterministic:
            return GravityField(self.constant, self.grid, None, self.fraction, self.compensation)
        random = None if self.random is None else GaussMarkov3(
            np.where(np.arange(3) == component, self.random.sigma, 0.0), self.random.correlation_m)
        return GravityField(None, None, random, self.fraction, None)


# --------------------------------------------------------------- the field each run sees

class Track:
    """Where the ship is at any time, for the field: distance travelled s [m], latitude and
    longitude [rad], from the trajectory on a grid of ``TRACK_GRID_S`` to ``t_end`` [s],
    linear in between."""

    def __init__(self, trajectory, t_end):
        n = int(np.ceil(t_end / TRACK_GRID_S)) + 1
        self.t = TRACK_GRID_S * np.arange(n + 1)
        truth = trajectory.at(self.t)
        speed = np.hypot(truth[:, cols.VN], truth[:, cols.VE])
        self.s = np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * TRACK_GRID_S)])
        self.lat, self.lon = truth[:, cols.LAT], truth[:, cols.LON]

    def at(self, t):
        """(s, lat, lon) at times t [s]."""
        return (np.interp(t, self.t, self.s), np.interp(t, self.t, self.lat),
                np.interp(t, self.t, self.lon))


class AlongTrack:
    """The residual disturbance each run of a batch sees along the track (``at``) and the
    increments it adds (``increments``).

    The random part is drawn per run from its own Generator (``rngs``, one per run: the
    field's stream of ``runs.seeding``), exactly at nodes ``NODES_PER_CORRELATION`` per
    correlation distance from s = 0 (its stationary distribution) to beyond the end of the
    track, and interpolated between them.
    """

    def __init__(self, gravity: GravityField, trajectory, t_end, rngs):
        self.gravity = gravity
        self.track = Track(trajectory, t_end)
        self.nodes = None
        if gravity.has_random:
            gm = gravity.random
            self.ds = gm.correlation_m / NODES_PER_CORRELATION
            n = int(self.track.s[-1] / self.ds) + 2
            Phi, Qd = gm.transition(self.ds)
            # in the scaled states both are the same for every D (beta ds = X_HALF / 200):
            # well conditioned, positive definite
            L0 = np.linalg.cholesky(gm.unit_stationary())
            Ld = np.linalg.cholesky(Qd)
            scale = gravity.fraction * gm.sigma
            self.nodes = np.array([_draw_nodes(n, Phi, L0, Ld, rng.standard_normal((n, 3, ORDER)))
                                   * scale[None, :, None] for rng in rngs])  # (runs, n, 3, ORDER)

    def at(self, r, t):
        """(N, 3) [m/s^2] run r's residual delta_g_n at times t [s]."""
        s, lat, lon = self.track.at(t)
        d = self.gravity.deterministic(lat, lon) if self.gravity.has_deterministic else np.zeros((len(t), 3))
        if self.nodes is not None:
            d += _hermite(self.nodes[r], s / self.ds, self.ds * self.gravity.random.beta)
        return d

    def increments(self, r, k0, dt, frames):
        """(n, 3) [m/s] run r's added velocity increments over samples k0 .. k0 + n - 1 of dt
        [s]: -C^T delta_g dt with C = frames (n, 3, 3) the IMU's attitude (C_bn, or the
        turntable's C_in) at each sample's midpoint, where the field is taken (the midpoint
        rule: off by theta^2 / 24 of the increment for a rotation theta per sample, 2e-7 at
        13 deg/s and 100 Hz; the field moves by far less in a sample)."""
        t = (k0 + 0.5 + np.arange(frames.shape[0])) * dt
        return -np.einsum("kji,kj->ki", frames, self.at(r, t)) * dt


@njit(cache=True)
def _draw_nodes(n, Phi, L0, Ld, w):
    """(n, 3, 3): the three components' states (value, slope, curvature) at n nodes, unit
    variance: x_0 = L0 w_0, x_k+1 = Phi x_k + Ld w_k+1 (w (n, 3, 3) standard normal)."""
    x = np.empty((n, 3, 3))
    for c in range(3):
        for i in range(3):
            x[0, c, i] = L0[i, 0] * w[0, c, 0] + L0[i, 1] * w[0, c, 1] + L0[i, 2] * w[0, c, 2]
        for k in range(1, n):
            for i in range(3):
                x[k, c, i] = (Phi[i, 0] * x[k - 1, c, 0] + Phi[i, 1] * x[k - 1, c, 1] + Phi[i, 2] * x[k - 1, c, 2]
                              + Ld[i, 0] * w[k, c, 0] + Ld[i, 1] * w[k, c, 1] + Ld[i, 2] * w[k, c, 2])
    return x


@njit(cache=True, nogil=True)
def _hermite(nodes, u, ds):
    """(N, 3): the value at fractional node positions u (N,) [node spacings] by cubic
    Hermite on the nodes' values and scaled slopes (nodes (n, 3, 3): y and y' / beta; ds
    the node spacing times beta, so that a slope per node spacing is y' / beta ds)."""
    out = np.empty((u.shape[0], 3))
    last = nodes.shape[0] - 2
    for k in range(u.shape[0]):
        i = min(max(int(np.floor(u[k])), 0), last)
        x = u[k] - i
        h00 = (1.0 + 2.0 * x) * (1.0 - x) ** 2
        h10 = x * (1.0 - x) ** 2
        h01 = x * x * (3.0 - 2.0 * x)
        h11 = x * x * (x - 1.0)
        for c in range(3):
            out[k, c] = (h00 * nodes[i, c, 0] + h10 * ds * nodes[i, c, 1]
                         + h01 * nodes[i + 1, c, 0] + h11 * ds * nodes[i + 1, c, 1])
    return out
