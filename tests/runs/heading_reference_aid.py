"""A toy aid plug-in, as a user adds one: a heading reference (a gyrocompass or a GNSS
compass), in this one module with its one registration; nothing in insbench is touched.

The reference gives the ship's true heading psi [rad] at ``rate_hz`` with white noise of
``sigma_deg``.  Its model measures z = psi_INS - psi_ref (wrapped into (-pi, pi]) against the
error state: the INS attitude C_bn^ carries the error phi that ``strapdown.correct_state``
takes out, C_bn^ = (I - [phi x]) C_bn (``docs/architecture.md``), so d psi = h . phi with,
from psi = atan2(C_10, C_00),

    h = [C_00 C_20, C_10 C_20, -(C_00^2 + C_10^2)] / (C_00^2 + C_10^2)

(level: d psi = -phi_D).  A scenario names this file in ``aiding.plugins`` and the section as
``aiding.heading_reference``.
"""

from dataclasses import dataclass

import numpy as np
from pydantic import Field

from insbench import attitude, units as u
from insbench.estimation import errormodel, measurements
from insbench.ins import strapdown
from insbench.runs import aid_registry
from insbench.scenario import aiding
from insbench.sensors import aids
from insbench.truth import trajectory as truth_cols


class HeadingReferenceSection(aiding.AidSection):
    """aiding.heading_reference: rate_hz, outages (``aiding.AidSection``) and its noise."""
    sigma_deg: float = Field(0.01, gt=0.0, le=10.0, description="white heading noise [deg]")

    def to_spec(self, t_nav):
        return HeadingReferenceSpec(self.rate_hz, self.sigma_deg * u.DEG, self.outages.to_outages(t_nav))


@dataclass(frozen=True)
class HeadingReferenceSpec:
    rate_hz: float
    sigma: float  # [rad]
    outages: aids.Outages


@dataclass
class HeadingRecord:
    t: np.ndarray  # (K,) [s]
    heading: np.ndarray  # (K,) [rad]
    valid: np.ndarray  # (K,) bool


def simulate(spec, trajectory, rng, t_start, t_end, at=None):
    """One run's record over (t_start, t_end]: the true heading plus white noise."""
    t, truth, _ = at or aids.truth_at_epochs(spec.rate_hz, trajectory, t_start, t_end)
    return HeadingRecord(t=t, heading=truth[:, truth_cols.YAW] + spec.sigma * rng.standard_normal(len(t)),
                         valid=~spec.outages.inside(t))


class HeadingReference(measurements.MeasurementModel):
    """z = psi_INS - psi_ref at the record's epochs (nothing elsewhere or where invalid)."""

    size = 1
    names = ("heading",)

    def __init__(self, layout, record, sigma):
        super().__init__(layout)
        self.record = record
        self._R = np.array([[sigma**2]])
        self._index = {k: i for i, k in enumerate(np.rint(record.t * 1e6).astype(np.int64).tolist())}

    @property
    def R(self):
        return self._R

    def measure(self, t, ins, truth, rng):
        k = self._index.get(int(np.rint(t * 1e6)))
        if k is None or not self.record.valid[k]:
            return None
        C = attitude.quat_to_dcm(ins[strapdown.Q])
        psi = np.arctan2(C[1, 0], C[0, 0])
        z = np.array([np.angle(np.exp(1j * (psi - self.record.heading[k])))])
        level = C[0, 0] ** 2 + C[1, 0] ** 2
        H = np.zeros((1, self.layout.n))
        H[0, errormodel.ATT] = [C[0, 0] * C[2, 0] / level, C[1, 0] * C[2, 0] / level, -1.0]
        return z, H, self._R

    def _measure(self, ins, truth, rng):  # ``measure`` above is the whole model
        raise NotImplementedError


AID = aid_registry.register(aid_registry.AidType(
    name="heading_reference", stream=16, section=HeadingReferenceSection, simulate=simulate,
    model=lambda sec, layout, rec, spec, dt: HeadingReference(layout, rec, spec.sigma),
    unit="rad", names=HeadingReference.names))
