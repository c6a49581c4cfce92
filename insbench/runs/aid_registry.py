"""The aids' registry: one entry per kind of aid a scenario can name.

An entry says everything the engine needs of an aid: its scenario section (the field of
``scenario.schema.Aiding`` of the same name), its random stream (``seeding``), its
simulator (``sensors.aids``: the record of a run), its measurement model
(``estimation.measurements``: the record against the INS, z and H through the error
model's Jacobians) with the kind of its compiled arithmetic, and the SI unit of its
innovations.  The worker, the summaries, the recording and the consistency check read the
aids from here and nowhere else.
"""

from dataclasses import dataclass
from typing import Callable

from insbench.estimation import measurements
from insbench.runs.seeding import DVL_STREAM, GNSS_STREAM, SPEED_LOG_STREAM
from insbench.sensors import aids


@dataclass(frozen=True)
class AidType:
    """One kind of aid.  ``model(section, layout, record, spec, dt)``: run r's measurement
    model of its simulated ``record`` (``spec``: the section's ``to_spec``; dt [s] the IMU
    interval, for lever arms on velocities); ``kind``: its row of ``measurements.measure_into``;
    ``unit``: the unit of its innovations in a column name ("m", "mps")."""

    name: str
    stream: int
    simulate: Callable
    model: Callable
    kind: int
    unit: str

    @property
    def rows(self):
        """Rows of its measurement (its NIS's degrees of freedom)."""
        return measurements.KIND_SIZE[self.kind]

    @property
    def innovation_names(self):
        """The names of its innovation rows (``nu_<name>`` series)."""
        return measurements.KIND_NAMES[self.kind]


def _told_sigma(section):
    """The velocity aids' sigma the filter is told [m/s]."""
    return section.filter_sigma_mps or section.sigma_mps


#: every aid a scenario can name, in the order of ``scenario.schema.AIDS``
AIDS = {a.name: a for a in (
    AidType("gnss", GNSS_STREAM, aids.simulate_gnss,
            lambda sec, layout, rec, spec, dt: measurements.GnssPosition(layout, rec, spec.lever_arm),
            measurements.GNSS_POSITION, "m"),
    AidType("speed_log", SPEED_LOG_STREAM, aids.simulate_speed_log,
            lambda sec, layout, rec, spec, dt: measurements.SpeedLog(
                layout, rec, _told_sigma(sec), spec.lever_arm, dt),
            measurements.SPEED_LOG, "mps"),
    AidType("dvl", DVL_STREAM, aids.simulate_dvl,
            lambda sec, layout, rec, spec, dt: measurements.DvlVelocity(
                layout, rec, _told_sigma(sec), spec.lever_arm, dt),
            measurements.DVL_VELOCITY, "mps"),
)}
