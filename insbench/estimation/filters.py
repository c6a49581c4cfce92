"""Navigation filters: one interface, and the error-state Kalman filter that implements it.

A filter is one object per run.  The runner (``runs.run``) drives it with the verbs of an
aided INS (KF-GINS's engine verbs):

* ``predict(Phi, Qd)``: propagate over one interval with the transition matrix Phi
  (n, n) and the discrete process noise Q_d (n, n) of ``estimation.covariance``;
* ``update(z, H, R)``: one measurement from a measurement model (``measurements``):
  z (m,), H (m, n), R (m, m); returns the innovation nu = z - H x (m,);
* ``feedback()``: the estimate of the states that are fed back into the INS, (n,) with
  zeros elsewhere; those states are reset to zero (closed loop);
* ``x`` (n,) and ``P`` (n, n): the estimate and its covariance.

A filter that propagates its own state (a total-state EKF, an unscented filter) overrides
``propagate(interval)`` instead of ``predict``: the runner hands it an :class:`Interval`,
the interval's measured increments, the INS states at its start and end, Phi and Q_d
along the truth, and two services: ``interval.propagate(states, bias)`` (the compiled
strapdown on any number of states, so that a Python filter does not pay Python per IMU
sample) and ``interval.model_at(ins_start, ins_end)`` (the filter's error model
linearised at given INS states).  The default ``propagate`` calls ``predict(Phi, Qd)``.

**Error convention** (declared once, for every filter of this interface): the state is
the error state of ``estimation.errormodel`` in the filter's own ``layout`` (the nine
navigation errors first, then the sensor blocks it estimates), every error *computed
minus true*, the attitude error the phi-angle (C_bn_computed = (I - [phi x]) C_bn_true).
So the INS is corrected by *subtracting* the fed-back estimate (``strapdown.correct``).

**Where the model is evaluated** (``linearisation``).  ``ErrorStateKF``, the default, takes
its Phi and Q_d at its own INS in every interval (``model_at_estimate``), as a ship's filter
does; ``TruthLinearisedKF`` takes them along the true trajectory: the oracle of the linear
covariance analysis, kept as its reference.  The aids' H are at the INS for both.

**Shared gains.**  A filter whose P and K do not depend on the measurement values nor on the
run (a linear Kalman filter with its models evaluated along the truth, as
``TruthLinearisedKF`` is) says so with ``shares_gains = True``.  For such a filter the
runner may compute P and K once for a batch (``alignment.filter_sequence``) and run the
per-run state update of the fine alignment in a compiled loop: the same
predict/update/feedback arithmetic on x alone, tested equal to driving the object
(``tests/estimation/test_filters.py``).  Any other filter carries its own P per run.

**Compiled or driven.**  Which of the two the runner does is one property of the filter's
class, ``compiled``: True only for a class whose arithmetic has a compiled twin in the
runner's loops (``ErrorStateKF`` and ``TruthLinearisedKF``: ``kf_predict``, ``kf_update``,
``model_at_estimate``), and only where the class says so itself (it is not inherited: a
subclass may change the arithmetic, so it is driven unless it declares ``compiled = True``
again).  ``runs_compiled(factory)`` is the runner's one test; ``driven(cls)`` drives a
compiled class through its verbs (as a check of the twin).
"""

from abc import ABC, abstractmethod
from collections import namedtuple
from dataclasses import dataclass

from numba import njit
import numpy as np
from filterpy.kalman import KalmanFilter

from insbench import attitude, earth
from insbench.earth import OMEGA_IE
from insbench.estimation import covariance, errormodel
from insbench.estimation.errormodel import N_NAV, StateLayout
from insbench.ins import strapdown


#: how the built-in filters discretise their model over an aided-navigation interval
#: (``covariance.taylor``, as a real ES-KF does); the alignment's shared-gain filter keeps
#: the exact ``van_loan`` of its sequence
NAVIGATION_DISCRETISATION = "taylor"


#: where a filter's model is evaluated (``linearisation``): at its own estimate (its INS), as
#: a real filter does, or along the true trajectory (the linear-covariance reference)
AT_ESTIMATE, ALONG_TRUTH = "estimate", "truth"
LINEARISATIONS = (AT_ESTIMATE, ALONG_TRUTH)


@dataclass(frozen=True)
class Tuning:
    """A filter's tuning against the truth model: its process noise Q_d and its measurement
    noise R are the truth's times these scales (the simulated sensors are not changed); the
    states it leaves out are its layout's business (``AlignmentConfig.filter_states``)."""
    process_noise_scale: float = 1.0
    measurement_noise_scale: float = 1.0

    def __post_init__(self):
        if not (self.process_noise_scale > 0 and self.measurement_noise_scale > 0):
            raise ValueError(f"Tuning: the scales must be > 0, got {self}")

    def Qd(self, Qd):
        """The filter's process noise from the truth's Q_d (any shape): the one place the
        process-noise scale is applied (alignment, aided navigation, closed loops)."""
        return self.process_noise_scale * Qd

    def R(self, R):
        """The filter's measurement noise from the truth's R (any shape, or R's diagonal):
        the one place the measurement-noise scale is applied."""
        return self.measurement_noise_scale * R


#: a filter's error model as the compiled kernels read it (``estimate_model``): its layout's
#: sensor slots (``errormodel.model_slots``), the spec's Gauss-Markov time constants, white
#: noises' PSD and Gauss-Markov drives (2, 3) each (``errormodel.model_noise``), the vertical
#: channel's mode and tau [s], and the tuning's process-noise scale
EstimateModel = namedtuple("EstimateModel", "slots gm_tau q gm_q vert_mode tau_v q_scale")


def estimate_model(layout: StateLayout, spec, vertical, process_noise_scale=1.0):
    """The ``EstimateModel`` of a filter's ``layout``, its ``ImuSpec``, the scenario's
    ``strapdown.VerticalChannel`` and its tuning's ``process_noise_scale``."""
    tau, q, gm_q = errormodel.model_noise(spec)
    return EstimateModel(errormodel.model_slots(layout), tau, q, gm_q, int(vertical.mode),
                         float(vertical.tau_s), float(process_noise_scale))


@njit(cache=True, nogil=True)
def model_at_estimate(model, ins_start, ins_end, dtheta, dv, dt, x, Phi, Qd):
    """Phi, Qd (n, n) <- the filter's model (an ``EstimateModel``) over one interval,
    linearised at its own INS instead of along the truth.

    The interval's kinematics as the INS knows them, the means over its k IMU samples that
    ``errormodel.KinematicsStream`` takes along the truth (the fields of ``errormodel.Kinematics``):
    position and velocity the mean of the INS states at the start and end (``ins.strapdown``
    layout); the attitude carried from the start's through the measured increments dtheta,
    dv (k, 3) [rad, m/s] less the filter's estimate x (n,) of the biases it has not fed back
    (its ``b_g``, ``gm_g``, ``b_a``, ``gm_a`` blocks; zero where fed back), at each sample's
    midpoint, with the navigation frame's turn omega_in t to first order; the means of C_bn,
    of C f (f_n), of C_ij w_l, C_ij f_l (W_g, W_a) and of c_j c_j^T (C2).  (The means, not the
    end's attitude times the mean increments: a ship rolling 3 deg/s turns 3 deg in a second,
    and C_end mean(f_b) would put 0.26 m/s^2 of gravity into the horizontal.)  F and Q from
    their one home (``errormodel.system_matrix_into``, ``process_noise_into``),
    ``covariance.taylor_into`` over k dt, Q_d times the tuning's scale.  What
    ``Interval.model_at`` and the compiled realizable ES-KF (``runs.navigator``) compute."""
    k = dtheta.shape[0]
    T = k * dt
    lat = 0.5 * (ins_start[strapdown.LAT] + ins_end[strapdown.LAT])
    h = 0.5 * (ins_start[strapdown.HGT] + ins_end[strapdown.HGT])
    v = np.empty(3)
    for i in range(3):
        v[i] = 0.5 * (ins_start[strapdown.VN + i] + ins_end[strapdown.VN + i])
    b = np.zeros((2, 3))  # the biases it estimates and has not fed back [rad/s, m/s^2]
    for t in range(2):
        for blk in ((errormodel.S_BG, errormodel.S_GMG), (errormodel.S_BA, errormodel.S_GMA))[t]:
            s0 = model.slots[blk]
            if s0 >= 0:
                for i in range(3):
                    b[t, i] += x[s0 + i]
    sl, cl = np.sin(lat), np.cos(lat)
    R_N, R_E, _ = earth.radii_gravity(sl, h)
    w_in = np.array([OMEGA_IE * cl + v[1] / (R_E + h), -v[0] / (R_N + h),
                     -OMEGA_IE * sl - v[1] * sl / cl / (R_E + h)])  # earth.omega_ie_n + omega_en_n
    q = np.empty(4)
    for i in range(4):
        q[i] = ins_start[strapdown.Q0 + i]
    q /= np.sqrt(q @ q)
    Cp = np.empty((3, 3))
    Cn = np.empty((3, 3))
    Cm = np.empty((3, 3))
    attitude.unit_quat_dcm_into(q, Cp)
    C = np.zeros((3, 3))
    f_n = np.zeros(3)
    W_g = np.zeros((3, 3, 3))
    W_a = np.zeros((3, 3, 3))
    C2 = np.zeros((3, 3, 3))
    w = np.empty(3)
    f = np.empty(3)
    # W_g, W_a are read only by the scale-factor and misalignment blocks (zero without them)
    w_read = model.slots[errormodel.S_SFG] >= 0 or model.slots[errormodel.S_MAG] >= 0
    f_read = model.slots[errormodel.S_SFA] >= 0 or model.slots[errormodel.S_MAA] >= 0
    for s in range(k):
        for i in range(3):
            w[i] = dtheta[s, i] / dt - b[0, i]
            f[i] = dv[s, i] / dt - b[1, i]
        h0, h1, h2 = 0.5 * dt * w[0], 0.5 * dt * w[1], 0.5 * dt * w[2]  # q <- q (1, w dt / 2)
        q0, q1, q2, q3 = q[0], q[1], q[2], q[3]
        q[0] = q0 - q1 * h0 - q2 * h1 - q3 * h2
        q[1] = q1 + q0 * h0 + q2 * h2 - q3 * h1
        q[2] = q2 + q0 * h1 - q1 * h2 + q3 * h0
        q[3] = q3 + q0 * h2 + q1 * h1 - q2 * h0
        q /= np.sqrt(q @ q)
        attitude.unit_quat_dcm_into(q, Cn)
        tau = (s + 0.5) * dt  # the sample's midpoint: (C_prev + C_next) / 2, less its n-frame turn
        for c in range(3):
            e0 = 0.5 * (Cp[0, c] + Cn[0, c])
            e1 = 0.5 * (Cp[1, c] + Cn[1, c])
            e2 = 0.5 * (Cp[2, c] + Cn[2, c])
            Cm[0, c] = e0 - tau * (w_in[1] * e2 - w_in[2] * e1)
            Cm[1, c] = e1 - tau * (w_in[2] * e0 - w_in[0] * e2)
            Cm[2, c] = e2 - tau * (w_in[0] * e1 - w_in[1] * e0)
        Cp[:, :] = Cn
        for a in range(3):
            f_n[a] += Cm[a, 0] * f[0] + Cm[a, 1] * f[1] + Cm[a, 2] * f[2]
            for c in range(3):
                C[a, c] += Cm[a, c]
                for l in range(3):
                    C2[c, a, l] += Cm[a, c] * Cm[l, c]
                    if w_read:
                        W_g[a, c, l] += Cm[a, c] * w[l]
                    if f_read:
                        W_a[a, c, l] += Cm[a, c] * f[l]
    C /= k
    f_n /= k
    W_g /= k
    W_a /= k
    C2 /= k
    n = Phi.shape[0]
    F = np.empty((n, n))
    Q = np.empty((n, n))
    errormodel.system_matrix_into(F, model.slots, model.gm_tau, lat, h, v, C, f_n, W_g, W_a,
                                  model.vert_mode, model.tau_v)
    errormodel.process_noise_into(Q, model.slots, model.q, model.gm_q, C2, model.vert_mode)
    covariance.taylor_into(F, Q, T, Phi, Qd)
    for i in range(n):
        for j in range(n):
            Qd[i, j] *= model.q_scale


@dataclass
class Interval:
    """One predict interval, as the runner hands it to ``NavigationFilter.propagate``.

    t [s from t = 0]: the interval's end; dt [s]: the IMU interval; Phi, Qd (n, n): the
    filter's model along the truth (``NAVIGATION_DISCRETISATION``); ins_start, ins_end
    (N_STATE,): the INS state (``ins.strapdown`` layout) after the last feedback and now
    (read-only); dtheta, dv (k, 3): the interval's measured increments, with the runner's
    bias compensation already removed (read-only, valid during the call).
    """
    t: float
    dt: float
    Phi: np.ndarray
    Qd: np.ndarray
    ins_start: np.ndarray
    ins_end: np.ndarray
    dtheta: np.ndarray
    dv: np.ndarray
    layout: StateLayout
    spec: object  #: the filter's ``ImuSpec`` (its tuning)
    vertical: strapdown.VerticalChannel
    h_ref: float  #: [m] the vertical channel's reference height
    process_noise_scale: float = 1.0  #: the filter's tuning (``Tuning``)
    #: the filter's ``EstimateModel`` (built from the fields above at the first ``model_at``
    #: where the runner does not hand it one)
    model: EstimateModel = None

    def propagate(self, states, bias=None):
        """(k, N_STATE): each of ``states`` (k, N_STATE) integrated over the interval by the
        compiled strapdown with the interval's increments, less its own sensor offsets
        ``bias`` (k, 2, 3) [rad/s, m/s^2] (gyro, accel; default zero).  A copy."""
        X = np.array(states, dtype=float, ndmin=2)
        b = np.zeros((X.shape[0], 2, 3)) if bias is None else np.asarray(bias, dtype=float)
        strapdown.integrate_many(X, self.dtheta, self.dv, self.dt, b,
                                 *self.vertical.kernel_args(self.h_ref))
        return X

    def model_at(self, ins_start=None, ins_end=None, x=None):
        """(Phi, Qd) (n, n) of the filter's error model over the interval, linearised at the
        given INS states (default: the runner's INS) instead of along the truth, with the
        tuning's process-noise scale (``model_at_estimate``); x (n,): the filter's error
        state, whose bias blocks not fed back correct the increments (default none)."""
        if self.model is None:
            self.model = estimate_model(self.layout, self.spec, self.vertical, self.process_noise_scale)
        n = self.layout.n
        Phi, Qd = np.empty((n, n)), np.empty((n, n))
        model_at_estimate(self.model, np.asarray(self.ins_start if ins_start is None else ins_start, dtype=float),
                          np.asarray(self.ins_end if ins_end is None else ins_end, dtype=float),
                          np.ascontiguousarray(self.dtheta), np.ascontiguousarray(self.dv), self.dt,
                          np.zeros(n) if x is None else np.asarray(x, dtype=float), Phi, Qd)
        return Phi, Qd


class NavigationFilter(ABC):
    """The interface (see the module docstring); ``layout`` is the filter's error-state layout."""

    layout: StateLayout
    shares_gains = False
    #: where its model is evaluated (``AT_ESTIMATE`` or ``ALONG_TRUTH``; None: as
    #: ``linearisation`` infers it)
    linearisation = None
    #: the runner runs this class's arithmetic in its compiled loops (module docstring);
    #: declared by the class itself, never inherited (``__init_subclass__``)
    compiled = False

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        if "compiled" not in vars(cls):
            cls.compiled = False

    def propagate(self, interval: Interval):
        """Propagate over one interval; by default ``predict(interval.Phi, interval.Qd)``."""
        self.predict(interval.Phi, interval.Qd)

    def predict(self, Phi, Qd):
        """Propagate x and P over one interval: Phi (n, n), Qd (n, n) (an error-state filter
        implements this; a filter that propagates its own state overrides ``propagate``)."""
        raise NotImplementedError(f"{type(self).__name__}: implement predict or propagate")

    @abstractmethod
    def update(self, z, H, R):
        """One measurement z (m,), H (m, n), R (m, m); returns the innovation (m,)."""

    @abstractmethod
    def feedback(self):
        """(n,) the fed-back states' estimate (zeros elsewhere); those states are reset."""

    @property
    @abstractmethod
    def x(self):
        """(n,) the error-state estimate."""

    @property
    @abstractmethod
    def P(self):
        """(n, n) its covariance."""

    @property
    def S(self):
        """(m, m) the innovation covariance of the last update, for a filter that keeps it
        (as filterpy's filters keep ``y``, ``S``, ``K``): override this property and the
        runner uses it for the NIS.  Not overridden, the runner computes H P H^T + R (R
        scaled by the tuning) from ``P`` before the update (so a filter written without it
        works unchanged)."""
        return None


def runs_compiled(factory):
    """Whether the runner runs ``factory``'s filters in its compiled loops: a
    ``NavigationFilter`` class that declares ``compiled = True`` (any other factory, a class
    or a callable, is driven through the verbs)."""
    return isinstance(factory, type) and issubclass(factory, NavigationFilter) and factory.compiled


def driven(cls):
    """A factory of ``cls``'s filters that the runner drives through the verbs even where
    ``cls`` is compiled (a check of the compiled twin, a timing of the Python object)."""
    def make(layout, P0, fed_back):
        return cls(layout, P0, fed_back)
    make.__name__ = f"driven_{cls.__name__}"
    return make


def gives_S(filt):
    """Whether ``filt`` keeps its innovation covariance (overrides ``NavigationFilter.S``)."""
    return type(filt).S is not NavigationFilter.S


class ErrorStateKF(NavigationFilter):
    """Closed-loop error-state Kalman filter, as a real ship's INS could run it (Groves
    2013, ch. 14; KF-GINS): its model over each interval linearised at its own corrected INS
    and its own sensor estimates (``Interval.model_at``: F and Q_d at the INS, Taylor-discretised
    as ``NAVIGATION_DISCRETISATION``), every aid's H at the INS (the measurement models'),
    its own P per run; filterpy's ``KalmanFilter`` for P and K, P symmetrised after each
    predict and update (``symmetrize``).  The default filter ("eskf").

    layout: the filter's ``StateLayout``; P0 (n, n) its initial covariance; fed_back (n,)
    bool: the states fed back into the INS and reset after each update (the navigation
    states always; sensor states where the scenario says so).  x starts at zero.
    """

    compiled = True  # kf_predict, kf_update, model_at_estimate: the runner's compiled loops
    linearisation = AT_ESTIMATE

    def __init__(self, layout: StateLayout, P0, fed_back):
        n = layout.n
        self.layout = layout
        self.fed_back = np.asarray(fed_back, dtype=bool)
        if self.fed_back.shape != (n,) or np.shape(P0) != (n, n):
            raise ValueError(f"{type(self).__name__}: P0 {np.shape(P0)} and fed_back "
                             f"{self.fed_back.shape} must fit the layout's {n} states")
        # dim_z is not used: every update passes its own H and R
        self._kf = KalmanFilter(dim_x=n, dim_z=1)
        self._kf.x = np.zeros((n, 1))
        self._kf.P = np.array(P0, dtype=float)

    def propagate(self, interval: Interval):
        """Predict with the model at the runner's INS and its own bias estimates
        (``Interval.model_at``)."""
        self.predict(*interval.model_at(x=self.x))

    def predict(self, Phi, Qd):
        self._kf.F, self._kf.Q = Phi, Qd
        self._kf.predict()
        symmetrize(self._kf.P)

    def update(self, z, H, R):
        self._kf.update(np.reshape(z, (-1, 1)), R=R, H=H)  # filterpy 2: z as a column
        symmetrize(self._kf.P)
        return self._kf.y[:, 0].copy()

    def feedback(self):
        x = self._kf.x
        out = np.where(self.fed_back, x[:, 0], 0.0)
        x[self.fed_back] = 0.0
        return out

    @property
    def x(self):
        return self._kf.x[:, 0]

    @property
    def P(self):
        return self._kf.P

    @property
    def F(self):
        """(n, n) the transition matrix of the last prediction."""
        return self._kf.F

    @property
    def K(self):
        """(n, m) the gain of the last update."""
        return self._kf.K

    @property
    def S(self):
        """(m, m) the innovation covariance of the last update."""
        return self._kf.S


class TruthLinearisedKF(ErrorStateKF):
    """The same closed-loop ES-KF with its model (Phi, Q_d) evaluated along the *truth*
    ("eskf_truth"): the linear-covariance reference, not a filter a ship could run.  Its P
    and K do not depend on the measurements nor on the run (``shares_gains``), so the runner
    computes them once per batch in the alignment (``alignment.filter_sequence``, exact
    ``covariance.van_loan``) and propagates each run's P with the truth's Taylor Phi, Q_d in
    the aided navigation; the closed-loop covariance (``closed_loop``) and the budget are
    this filter's."""

    shares_gains = True
    compiled = True
    linearisation = ALONG_TRUTH
    propagate = NavigationFilter.propagate  # predict(interval.Phi, interval.Qd): the truth's


def linearisation(factory):
    """Where ``factory``'s filters take their model: ``AT_ESTIMATE`` or ``ALONG_TRUTH``, as
    the class declares (``linearisation``), else ``ALONG_TRUTH`` for a class that only
    implements ``predict`` (it is handed Phi, Q_d along the truth) and ``AT_ESTIMATE`` for one
    that overrides ``propagate`` (a total-state EKF, an unscented filter); None for a factory
    that is not a ``NavigationFilter`` class (a callable: it cannot be told before it runs)."""
    if not (isinstance(factory, type) and issubclass(factory, NavigationFilter)):
        return None
    declared = getattr(factory, "linearisation", None)
    if declared in LINEARISATIONS:
        return declared
    return ALONG_TRUTH if factory.propagate is NavigationFilter.propagate else AT_ESTIMATE


# --- the compiled twin of ErrorStateKF's arithmetic (filterpy's predict and Joseph-form
# update, each followed by ``symmetrize``), for the runner's compiled aided loop; tested
# equal in tests/estimation/test_filters.py ---

@njit(cache=True, nogil=True)
def symmetrize(P):
    """P <- (P + P^T) / 2 in place (n, n).

    Neither a product F P F^T nor the Joseph form keeps P exactly symmetric in floating
    point, and the antisymmetric part they leave is not damped: the gain K = P H^T S^-1 of
    an asymmetric P feeds it back, and where P is nearly singular (tilt and velocity
    correlated to 1 - 1e-15 at rest) it grows by about 2 per 100 GNSS updates, until S is
    no longer finite (measured: a 2.5 h GNSS-aided run at 1 Hz, the asymmetry of P's
    correlations from 1e-15 to 1e-12 in 600 updates, then NaN in the 10th chunk).
    Symmetrised after every step it stays at rounding."""
    n = P.shape[0]
    for i in range(n):
        for j in range(i + 1, n):
            s = 0.5 * (P[i, j] + P[j, i])
            P[i, j] = s
            P[j, i] = s


@njit(cache=True, nogil=True)
def kf_predict(x, P, F, Q):
    """x <- F x, P <- F P F^T + Q in place, then ``symmetrize``: x (n,), P (n, n), F (n, n),
    Q (n, n).  numba's matrix products: the same BLAS products as filterpy's ``predict``, so
    the compiled path and the driven ``ErrorStateKF`` start each update from the same P to
    the last bit (a loop over Phi's nonzeros was 1.3x faster but differed by 4e-10 relative
    in the innovations of a turning ship's 30 min: tests/estimation/test_filters.py)."""
    x[:] = F @ x
    P[:, :] = F @ P @ F.T + Q
    symmetrize(P)


@njit(cache=True, nogil=True)
def cholesky_solve_rows(S, B, out):
    """out <- B S^-1 (k, m) for a symmetric positive definite S (m, m) and B (k, m), by the
    Cholesky factor of S in plain loops (m <= 9 here: no LAPACK call, no allocation but the
    factor).  Raises ``np.linalg.LinAlgError`` where S is not finite or not positive
    definite (a filter whose covariance has broken down)."""
    m = S.shape[0]
    L = np.zeros((m, m))
    for j in range(m):
        d = S[j, j]
        for k in range(j):
            d -= L[j, k] * L[j, k]
        if not d > 0.0 or not np.isfinite(d):
            raise np.linalg.LinAlgError("the innovation covariance is not positive definite")
        L[j, j] = np.sqrt(d)
        for i in range(j + 1, m):
            s = S[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            L[i, j] = s / L[j, j]
    for r in range(B.shape[0]):  # solve L y = b, then L^T x = y, for each row b of B
        for i in range(m):
            s = B[r, i]
            for k in range(i):
                s -= L[i, k] * out[r, k]
            out[r, i] = s / L[i, i]
        for i in range(m - 1, -1, -1):
            s = out[r, i]
            for k in range(i + 1, m):
                s -= L[k, i] * out[r, k]
            out[r, i] = s / L[i, i]


@njit(cache=True, nogil=True)
def _nonzero_columns(H):
    """(cols (m, n), nnz (m,)): each row's nonzero columns of H (m, n), in order."""
    m, n = H.shape
    cols = np.empty((m, n), dtype=np.int64)
    nnz = np.zeros(m, dtype=np.int64)
    for i in range(m):
        for k in range(n):
            if H[i, k] != 0.0:
                cols[i, nnz[i]] = k
                nnz[i] += 1
    return cols, nnz


@njit(cache=True, nogil=True)
def _times_transpose(A, H, cols, nnz):
    """A H^T (n, m) of A (n, n) and H (m, n), summed over H's nonzeros (cols, nnz:
    ``_nonzero_columns``) in order."""
    n, m = A.shape[0], H.shape[0]
    out = np.empty((n, m))
    for i in range(n):
        for j in range(m):
            s = 0.0
            for c in range(nnz[j]):
                k = cols[j, c]
                s += A[i, k] * H[j, k]
            out[i, j] = s
    return out


@njit(cache=True, nogil=True)
def kf_update(x, P, z, H, r):
    """One update in place with z (m,), H (m, n) and a diagonal R = diag(r) (m,), as
    filterpy's ``KalmanFilter.update``: K = P H^T S^-1, S = H P H^T + R, x += K (z - H x),
    P = (I - K H) P (I - K H)^T + K R K^T, then ``symmetrize``.  Returns the innovation
    (m,) and S (m, m).

    The Joseph form in O(n^2 m) operations, not the O(n^3) of its two products with the
    n x n matrix I - K H: with B = (I - K H) P = P - K (P H^T)^T,
    (I - K H) P (I - K H)^T = B - (B H^T) K^T, so P <- B + (K R - B H^T) K^T (the same
    algebra; it differs from filterpy only in the order of the floating-point operations).
    Plain loops over H's nonzeros (an aid sees a few states) on the small matrices of a
    navigation filter (n ~ 15, m <= 9), where numba's calls to BLAS and LAPACK cost more
    than the arithmetic; S^-1 by its Cholesky factor (``cholesky_solve_rows``): 2.0x the
    speed of the matrix-product form with ``inv`` (``benchmarks/bench_filter_kernels.py``)."""
    n, m = x.shape[0], z.shape[0]
    cols, nnz = _nonzero_columns(H)
    nu = np.empty(m)
    for i in range(m):
        s = z[i]
        for c in range(nnz[i]):
            k = cols[i, c]
            s -= H[i, k] * x[k]
        nu[i] = s
    PHT = _times_transpose(P, H, cols, nnz)
    S = np.empty((m, m))
    for i in range(m):
        for j in range(m):
            s = r[i] if i == j else 0.0
            for c in range(nnz[i]):
                k = cols[i, c]
                s += H[i, k] * PHT[k, j]
            S[i, j] = s
    K = np.empty((n, m))
    cholesky_solve_rows(S, PHT, K)  # K = P H^T S^-1
    for i in range(n):
        s = 0.0
        for j in range(m):
            s += K[i, j] * nu[j]
        x[i] += s
    for i in range(n):  # P <- B = P - K PHT^T
        for j in range(n):
            s = P[i, j]
            for k in range(m):
                s -= K[i, k] * PHT[j, k]
            P[i, j] = s
    BHT = _times_transpose(P, H, cols, nnz)
    for i in range(n):  # P <- B + (K R - B H^T) K^T
        for j in range(n):
            s = P[i, j]
            for k in range(m):
                s += (K[i, k] * r[k] - BHT[i, k]) * K[j, k]
            P[i, j] = s
    symmetrize(P)
    return nu, S


def fed_back_mask(layout: StateLayout, sensor_blocks=()):
    """(n,) bool: the navigation states and the named sensor blocks of ``layout``."""
    mask = np.zeros(layout.n, dtype=bool)
    mask[:N_NAV] = True
    for name in sensor_blocks:
        if name in layout:
            mask[layout[name]] = True
    return mask
