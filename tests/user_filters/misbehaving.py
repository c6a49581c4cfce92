"""Filters that break the contract of ``docs/filters.md`` in one way each, for the tests of
``runs.filter_contract``: each is the minimal filter with one fault.  ``FAULT_T`` [s]: the
epoch of the fine alignment from which the faults that need an epoch appear."""

import os
import sys
import time

import numpy as np

from minimal_filter import MinimalKF

FAULT_T = 400.0  # s from t = 0: inside the fine alignment of the tests' scenarios
SLEEP_ENV, STAMP_ENV = "INSBENCH_TEST_FILTER_SLEEPS", "INSBENCH_TEST_FILTER_SLEEP_STAMPS"


class _Clock(MinimalKF):
    """MinimalKF counting its time from its predicts (the alignment's update interval)."""

    interval = 1.0

    def __init__(self, layout, P0, fed_back):
        super().__init__(layout, P0, fed_back)
        self.k = 0

    def predict(self, Phi, Qd):
        super().predict(Phi, Qd)
        self.k += 1

    @property
    def late(self):
        return self.k >= 100


class RaisesInInit(MinimalKF):
    def __init__(self, layout, P0, fed_back):
        raise RuntimeError("cannot start")


class RaisesInUpdate(_Clock):
    def update(self, z, H, R):
        if self.late:
            raise ValueError("singular matrix in my gain")
        return super().update(z, H, R)


class Abstract(MinimalKF.__mro__[1]):  # NavigationFilter without feedback, x or P
    def __init__(self, layout, P0, fed_back):
        self.layout = layout

    def update(self, z, H, R):
        return z


class InnovationOneLonger(MinimalKF):
    def update(self, z, H, R):
        return np.append(super().update(z, H, R), 0.0)


class InnovationOfStrings(MinimalKF):
    def update(self, z, H, R):
        return np.array(["nu"] * len(super().update(z, H, R)))


class InnovationRagged(MinimalKF):
    def update(self, z, H, R):
        nu = super().update(z, H, R)
        return [nu[0], list(nu[1:])]


class FeedbackOneShorter(MinimalKF):
    def feedback(self):
        return super().feedback()[:-1]


class PSmaller(MinimalKF):
    @property
    def P(self):
        return self._P[:-1, :-1]


class NoLayout(MinimalKF):
    def __init__(self, layout, P0, fed_back):
        super().__init__(layout, P0, fed_back)
        del self.layout


class _SpoilsP(_Clock):
    """Its P, from the 100th interval on, as ``spoil`` changes a copy of it."""

    @property
    def P(self):
        return self.spoil(self._P.copy()) if self.late else self._P


class NegativeVariance(_SpoilsP):
    """P asymmetric with a negative variance."""

    def spoil(self, P):
        P[3, 4] += 1.0
        P[3, 3] = -P[3, 3]
        return P


class Asymmetric(_SpoilsP):
    """P asymmetric (a real filter that forgot to symmetrise, much worse)."""

    def spoil(self, P):
        P[3, 4] += 1e-3 * np.sqrt(P[3, 3] * P[4, 4])
        return P


class NotPositive(_SpoilsP):
    """P symmetric, no negative variance, but not positive semi-definite."""

    def spoil(self, P):
        P[3, 4] = P[4, 3] = 2.0 * np.sqrt(P[3, 3] * P[4, 4])
        return P


class ReturnsNone(MinimalKF):
    def update(self, z, H, R):
        super().update(z, H, R)


class NaNFromEpoch(_Clock):
    def update(self, z, H, R):
        nu = super().update(z, H, R)
        if self.late:
            self._x[5] = np.nan
        return nu


class Sleeps(_Clock):
    def update(self, z, H, R):
        if self.late:
            time.sleep(1e6)
        return super().update(z, H, R)


class SleepsWhenTold(_Clock):
    """Sleeps only where the environment says so (``SLEEP_ENV`` = "1"): the same filter, and
    so the same scenario, first whole, then hanging in the runs a resume adds; the wall time
    [s since the epoch] at which it starts to sleep appended to the file ``STAMP_ENV`` names."""

    def update(self, z, H, R):
        if self.late and os.environ.get(SLEEP_ENV) == "1":
            with open(os.environ[STAMP_ENV], "a") as f:
                f.write(f"{time.time()}\n")
            time.sleep(1e6)
        return super().update(z, H, R)


class LoopsForever(_Clock):
    def update(self, z, H, R):
        while self.late:
            pass
        return super().update(z, H, R)


class Exits(_Clock):
    def update(self, z, H, R):
        if self.late:
            sys.exit(0)
        return super().update(z, H, R)
