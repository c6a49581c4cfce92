"""A deliberately minimal user filter, in a file of its own: insbench knows nothing of it.

Plain numpy, the error-state convention of insbench's interface, no shared gains: the bench
drives it epoch by epoch.  ``insbench run SCENARIO --filter minimal_filter:MinimalKF`` from
this directory (the module is found on the working directory).
"""

import numpy as np

from insbench.estimation.filters import NavigationFilter


class MinimalKF(NavigationFilter):
    def __init__(self, layout, P0, fed_back):
        self.layout, self.fed_back = layout, np.asarray(fed_back, dtype=bool)
        self._x, self._P = np.zeros(layout.n), np.array(P0, dtype=float)

    def predict(self, Phi, Qd):
        self._x = Phi @ self._x
        self._P = Phi @ self._P @ Phi.T + Qd

    def update(self, z, H, R):
        nu = z - H @ self._x
        K = np.linalg.solve(H @ self._P @ H.T + R, H @ self._P).T
        self._x = self._x + K @ nu
        I_KH = np.eye(self.layout.n) - K @ H
        self._P = I_KH @ self._P @ I_KH.T + K @ R @ K.T
        self._P = 0.5 * (self._P + self._P.T)  # keep it symmetric (docs/filters.md)
        return nu

    def feedback(self):
        out = np.where(self.fed_back, self._x, 0.0)
        self._x[self.fed_back] = 0.0
        return out

    @property
    def x(self):
        return self._x

    @property
    def P(self):
        return self._P


class NotAFilter:
    """For the refusal test: not a NavigationFilter."""
