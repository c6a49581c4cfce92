"""An unscented navigation filter written against insbench's public interface alone.

It is what a third party would write: nothing in insbench knows it, and a scenario (or
``insbench run --filter examples/filters/ukf.py:NavigationUKF``) names it by file and
class.  It uses filterpy's ``UnscentedKalmanFilter`` and its scaled sigma points.

The state is the interface's error state (``insbench.estimation.errormodel``: INS minus
truth, the attitude the phi-angle, then the sensor blocks), so feedback and reset are those
of the error-state filter.  What makes it unscented is the propagation: every sigma point
is a hypothesis of the *true* state (the INS corrected by the point), integrated over the
interval by insbench's compiled strapdown (``Interval.propagate``) with the measured
increments less the point's own residual biases, and compared again with the INS at the
end.  Nothing is linearised in the propagation, so a large heading error is carried
through the mechanization itself.

The attitude lives on its manifold: the mean of the sigma points' phi is the weighted
rotation mean (iterated on rotation vectors about the current mean), the residual of two
phi is the rotation vector of R(a) R(b)^T, and the update composes rotations.  The
measurements are the bench's linear models (z = H x + v), passed through h(x) = H x.
"""

import numpy as np
from filterpy.kalman import MerweScaledSigmaPoints, UnscentedKalmanFilter

from insbench.attitude import attitude_error, quat_conj, quat_mult, quat_to_rotvec, rotvec_to_quat
from insbench.estimation import errormodel
from insbench.estimation.filters import NavigationFilter
from insbench.ins import strapdown

ATT, VEL, POS = errormodel.ATT, errormodel.VEL, errormodel.POS


def _compose(a, b):
    """Rotation vector of R(a) R(b) (..., 3)."""
    return quat_to_rotvec(quat_mult(rotvec_to_quat(a), rotvec_to_quat(b)))


def residual(a, b):
    """a - b on the state's manifold: the attitude by R(a) R(b)^T, the rest by subtraction;
    a (..., n) (one state or a stack of them), b (n,) or (..., n)."""
    d = np.subtract(a, b)
    qb = quat_conj(rotvec_to_quat(np.asarray(b)[..., ATT]))
    d[..., ATT] = quat_to_rotvec(quat_mult(rotvec_to_quat(np.asarray(a)[..., ATT]), qb))
    return d


def state_add(x, dx):
    """x + dx on the manifold (residual(state_add(x, dx), x) = dx): the attitude by
    R(dx) R(x); x (n,) or (..., n), dx (..., n)."""
    out = np.add(x, dx)
    out[..., ATT] = _compose(np.asarray(dx)[..., ATT], np.asarray(x)[..., ATT])
    return out


def state_mean(sigmas, Wm, iterations=3):
    """The weighted mean of sigma points, the attitude by iterated rotation averaging."""
    mean = Wm @ sigmas
    phi = sigmas[0, ATT].copy()
    q_points = rotvec_to_quat(sigmas[:, ATT])
    for _ in range(iterations):
        q_conj = quat_conj(rotvec_to_quat(phi))
        r = quat_to_rotvec(quat_mult(q_points, q_conj[None]))
        phi = _compose(Wm @ r, phi)
    mean[ATT] = phi
    return mean


def psd_sqrt(P):
    """U (n, n) with U^T U = P for a positive semi-definite P whose states differ in scale by
    many orders (rad^2 beside m^2) and may be exactly known (zero variance, where a Cholesky
    factor does not exist): the eigen-decomposition of the correlation matrix, scaled back."""
    d = np.sqrt(np.clip(np.diag(P), 0.0, None))
    inv = np.where(d > 0, 1.0 / np.where(d > 0, d, 1.0), 0.0)
    w, V = np.linalg.eigh(inv[:, None] * P * inv[None, :])
    return (np.sqrt(np.clip(w, 0.0, None))[:, None] * V.T) * d[None, :]


class _ManifoldPoints(MerweScaledSigmaPoints):
    """filterpy's scaled sigma points and weights, the points formed on the manifold at once:
    x, x (+) U_k, x (+) -U_k with U^T U = (n + lambda) P."""

    def sigma_points(self, x, P):
        n = self.n
        U = self.sqrt((n + self.alpha**2 * (n + self.kappa) - n) * P)
        return np.vstack([x[None], state_add(x, np.vstack([U, -U]))])


def _unscented_transform(sigmas, Wm, Wc, noise_cov=None, mean_fn=None, residual_fn=None):
    """filterpy's unscented transform, with the residuals of all points at once."""
    x = state_mean(sigmas, Wm)
    y = residual(sigmas, x)
    P = y.T @ (Wc[:, None] * y)
    return x, P if noise_cov is None else P + noise_cov


def _unscented_transform_z(sigmas, Wm, Wc, noise_cov=None, mean_fn=None, residual_fn=None):
    """The measurement's unscented transform (z is linear and Euclidean)."""
    z = Wm @ sigmas
    y = sigmas - z[None]
    return z, y.T @ (Wc[:, None] * y) + noise_cov


class _BatchUKF(UnscentedKalmanFilter):
    """filterpy's UKF with the process function called once on all sigma points and the
    transforms on the manifold vectorised (``_unscented_transform``)."""

    def compute_process_sigmas(self, dt, fx=None, **fx_args):
        sigmas = self.points_fn.sigma_points(self.x, self.P)
        self.sigmas_f[:] = (fx or self.fx)(sigmas, dt, **fx_args)

    def cross_variance(self, x, z, sigmas_f, sigmas_h):
        return residual(sigmas_f, x).T @ (self.Wc[:, None] * (sigmas_h - z[None]))


class NavigationUKF(NavigationFilter):
    """Unscented error-state filter (module docstring).  layout, P0, fed_back: as the
    interface gives them; alpha, beta, kappa: filterpy's scaled sigma points (alpha = 1,
    kappa = 0: all weights positive, points at sqrt(n) sigma)."""

    def __init__(self, layout, P0, fed_back, alpha=1.0, beta=2.0, kappa=0.0):
        n = layout.n
        self.layout, self.fed_back = layout, np.asarray(fed_back, dtype=bool)
        points = _ManifoldPoints(n, alpha, beta, kappa, sqrt_method=psd_sqrt)
        self._ukf = _BatchUKF(dim_x=n, dim_z=1, dt=1.0, hx=None, fx=self._fx, points=points,
                              x_mean_fn=state_mean, residual_x=residual, state_add=state_add)
        self._ukf.x = np.zeros(n)
        self._ukf.P = np.array(P0, dtype=float)
        self._sensors = slice(errormodel.N_NAV, n)

    def _fx(self, sigmas, dt, interval):
        """The sigma points (k, n) at the interval's end: each one's true state integrated."""
        X = np.repeat(interval.ins_start[None], len(sigmas), axis=0)
        strapdown.correct(X, sigmas[:, ATT], sigmas[:, VEL], sigmas[:, POS])  # INS - error = truth
        bias = np.zeros((len(sigmas), 2, 3))
        for s, name in enumerate(("b_g", "b_a")):
            if name in self.layout:
                bias[:, s] = sigmas[:, self.layout[name]]
        X = interval.propagate(X, bias)
        ins = interval.ins_end
        out = np.empty_like(sigmas)
        out[:, ATT] = attitude_error(ins[strapdown.Q][None], X[:, strapdown.Q])
        out[:, VEL] = ins[strapdown.V][None] - X[:, strapdown.V]
        out[:, POS] = ins[[strapdown.LAT, strapdown.LON, strapdown.HGT]][None] - X[:, [
            strapdown.LAT, strapdown.LON, strapdown.HGT]]
        Phi_s = self._Phi[self._sensors, self._sensors]
        out[:, self._sensors] = sigmas[:, self._sensors] @ Phi_s.T
        return out

    def propagate(self, interval):
        # the sensor states' transition and the process noise from the error model at the
        # bench's INS (its own estimate), not along the truth: what a real filter has
        self._Phi, self._ukf.Q = interval.model_at()
        self._ukf.predict(UT=_unscented_transform, fx=self._fx, interval=interval)

    def update(self, z, H, R):
        self._ukf.update(np.asarray(z, dtype=float), R=R, UT=_unscented_transform_z,
                         hx=lambda x: H @ x)
        return np.asarray(self._ukf.y, dtype=float).copy()

    def feedback(self):
        x = self._ukf.x
        out = np.where(self.fed_back, x, 0.0)
        x[self.fed_back] = 0.0
        return out

    @property
    def x(self):
        return self._ukf.x

    @property
    def P(self):
        return self._ukf.P

    @property
    def S(self):
        """(m, m) the innovation covariance of the last update, from the sigma points."""
        return self._ukf.S
