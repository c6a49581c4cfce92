"""Total-state extended Kalman filter: Euler attitude, velocity, position and the IMU biases.

The filter's state is the navigation state itself, x = [roll, pitch, yaw, v_N, v_E, v_D,
lat, lon, h, b_g, b_a] in the slots of its ``errormodel.StateLayout`` (the Euler angles
where the error state has phi), [rad, m/s, rad, rad, m, rad/s, m/s^2].  Its navigation part
is propagated by the nonlinear mechanization: the INS the runner integrates, with the
IMU compensated by the filter's bias estimate, *is* that estimate.  Its covariance P is of
the estimation error delta = x_hat - x_true in these coordinates, propagated with the
Jacobian taken **at the estimate** (``Interval.model_at``: F from the INS's own position,
velocity, attitude and measured increments), and updated additively; nothing is reset.

Against the error state e of ``errormodel`` (INS minus truth; the interface's convention),

    e = G delta,   G = blockdiag(-C_bn E_b, I_3, I_3, -I),

with E_b the body rates per Euler rate (omega_nb^b = E_b [roll, pitch, yaw]'): a change
d of the Euler angles turns the body by C_bn E_b d in n, and the phi-angle is minus that;
the biases enter e as what is left after compensation, b - b_hat = -delta_b.  So

    Phi_x = G_end^-1 Phi_e G_start,   Q_x = G_end^-1 Q_e G_end^-T,   H_x = H_e G

for the error model's Phi_e, Q_e and a measurement model's H_e, and ``P``, ``x`` are read
out in the interface's convention as G P G^T and G delta_hat.  The Euler angles are
additive, so a large heading error is carried without the small-angle reset an ES-KF
makes (and with the linearisation of the Euler kinematics instead).
"""

import numpy as np

from insbench.attitude import attitude_error, dcm_to_euler, euler_to_quat, quat_to_dcm
from insbench.estimation import errormodel
from insbench.estimation.filters import NavigationFilter
from insbench.ins import strapdown

#: the Euler angles' slots in the filter's state (where the error state has phi)
ROLL, PITCH, YAW = errormodel.PHIN, errormodel.PHIN + 1, errormodel.PHIN + 2
#: the sensor blocks it estimates: those the runner compensates the IMU with
BIAS_BLOCKS = ("b_g", "b_a")


def euler_of(ins):
    """(roll, pitch, yaw) [rad] of an INS state (``ins.strapdown`` layout)."""
    yaw, pitch, roll = dcm_to_euler(quat_to_dcm(ins[strapdown.Q]))
    return np.array([roll, pitch, yaw])


def euler_body_matrix(roll, pitch):
    """E_b (3, 3): omega_nb^b = E_b [roll, pitch, yaw]' for ZYX Euler angles."""
    sr, cr, sp, cp = np.sin(roll), np.cos(roll), np.sin(pitch), np.cos(pitch)
    return np.array([[1.0, 0.0, -sp], [0.0, cr, sr * cp], [0.0, -sr, cr * cp]])


def error_map(layout, ins):
    """G (n, n): the error state e = G delta at the INS state ``ins`` (module docstring)."""
    G = np.eye(layout.n)
    C_bn = quat_to_dcm(ins[strapdown.Q])
    _, pitch, roll = dcm_to_euler(C_bn)  # euler_of, with the C_bn it is taken from
    G[errormodel.ATT, errormodel.ATT] = -C_bn @ euler_body_matrix(roll, pitch)
    for name in BIAS_BLOCKS:
        if name in layout:
            G[layout[name], layout[name]] = -np.eye(3)
    return G


class TotalStateEKF(NavigationFilter):
    """The total-state EKF of the module docstring, behind ``filters.NavigationFilter``.

    layout: the filter's ``StateLayout`` (navigation and at most the bias blocks); P0 (n, n)
    the initial covariance in the interface's convention (phi, ...), converted at the
    first interval's INS attitude; fed_back: accepted for the interface (the filter always
    applies its whole estimate: a total state has nothing to reset).
    """

    def __init__(self, layout, P0, fed_back=None):
        extra = [b for b, _, _ in layout.blocks if b not in BIAS_BLOCKS]
        if extra:
            raise ValueError(f"TotalStateEKF estimates the biases {BIAS_BLOCKS} only, not {extra}")
        self.layout = layout
        self._P0 = np.array(P0, dtype=float)
        self._P = None  # of delta, from the first interval
        self._G = None
        self._ins = None
        self._delta = np.zeros(layout.n)
        self._S = None  # the innovation covariance of the last update

    def propagate(self, interval):
        G_start = error_map(self.layout, interval.ins_start)
        if self._P is None:
            Gi = np.linalg.inv(G_start)
            self._P = Gi @ self._P0 @ Gi.T
        Phi_e, Q_e = interval.model_at()
        G_end = error_map(self.layout, interval.ins_end)
        Gi = np.linalg.inv(G_end)
        Phi = Gi @ Phi_e @ G_start
        self._P = Phi @ self._P @ Phi.T + Gi @ Q_e @ Gi.T
        self._G, self._ins = G_end, interval.ins_end
        self._delta[:] = 0.0

    def update(self, z, H, R):
        Hx = H @ self._G
        S = self._S = Hx @ self._P @ Hx.T + R
        K = np.linalg.solve(S, Hx @ self._P).T
        self._delta += K @ (z - Hx @ self._delta)
        IKH = np.eye(self.layout.n) - K @ Hx
        self._P = IKH @ self._P @ IKH.T + K @ R @ K.T
        return np.array(z, dtype=float)

    @property
    def S(self):
        """(m, m) the innovation covariance of the last update, in the INS's error terms."""
        return self._S

    def feedback(self):
        """The correction that makes the INS the updated estimate: phi of the INS against the
        new Euler angles, the velocity and position corrections, and the bias increments
        (the runner adds them to its compensation, which then holds the new estimate)."""
        d = self._delta
        fb = np.zeros(self.layout.n)
        if not np.any(d):
            return fb
        roll, pitch, yaw = euler_of(self._ins) - d[errormodel.ATT]
        fb[errormodel.ATT] = attitude_error(self._ins[strapdown.Q], euler_to_quat(yaw, pitch, roll))
        fb[errormodel.VEL], fb[errormodel.POS] = d[errormodel.VEL], d[errormodel.POS]
        for name in BIAS_BLOCKS:
            if name in self.layout:
                fb[self.layout[name]] = -d[self.layout[name]]
        self._delta = np.zeros(self.layout.n)
        return fb

    @property
    def x(self):
        return np.zeros(self.layout.n) if self._G is None else self._G @ self._delta

    @property
    def P(self):
        return self._P0 if self._G is None else self._G @ self._P @ self._G.T
