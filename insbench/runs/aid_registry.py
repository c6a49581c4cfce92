"""The aids' registry: one entry per kind of aid a scenario can name.

An entry says everything the engine needs of an aid: its scenario section (a class of
``scenario.schema``, under ``aiding.<name>``), its random stream (``seeding``), its
simulator (the record of a run), its measurement model (the record against the INS, z and H
through the error model's Jacobians), its innovations' names and SI unit.  The worker, the
summaries, the recording, the covariance and the consistency check read the aids from here
and nowhere else.

The built-in aids (GNSS position, speed log, DVL) are below; their arithmetic is compiled
(``measurements.measure_into``, a row per ``kind``), so they run on the compiled aided loop.

A plug-in aid is one module and one call, ``register(AidType(...))``, in that module: its
section (an ``aiding.AidSection`` subclass with ``to_spec``), its simulator and its
``MeasurementModel`` (asked through ``measure``: the filter is then driven through the
interface).  A scenario names the module in ``aiding.plugins`` and its section as
``aiding.<name>`` (``tests/runs/heading_reference_aid.py``, a toy heading reference).
"""

from dataclasses import dataclass
from typing import Callable, Optional

from insbench.estimation import measurements
from insbench.runs.seeding import DVL_STREAM, GNSS_STREAM, SPEED_LOG_STREAM, RESERVED_STREAMS
from insbench.scenario import aiding
from insbench.sensors import aids


@dataclass(frozen=True)
class AidType:
    """One kind of aid.

    name : the key of its section under ``aiding``.
    stream : its random stream's purpose (``seeding.purpose_stream``), its own.
    section : the class of its scenario section (``to_spec(t_nav)`` its simulator's spec,
        which has ``rate_hz``).
    simulate : ``simulate(spec, trajectory, rng, t0, t1, at)`` -> its record of one run over
        [t0, t1] s (``at``: the truth at its epochs, ``sensors.aids.truth_at_epochs``).
    model : ``model(section, layout, record, spec, dt)`` -> run r's ``MeasurementModel`` of
        its record (dt [s] the IMU interval, for lever arms on velocities).
    unit : the SI unit of its innovations in a column name ("m", "mps", "rad").
    kind : its row of ``measurements.measure_into`` (a compiled aid), else None.
    names : its innovation rows' names (``nu_<name>`` series; default: the kind's); their
        number is its NIS's degrees of freedom.
    """

    name: str
    stream: int
    section: type
    simulate: Callable
    model: Callable
    unit: str
    kind: Optional[int] = None
    names: tuple = None

    def __post_init__(self):
        if self.names is None:
            if self.kind is None:
                raise ValueError(f"aid {self.name!r}: name its innovation rows (names)")
            object.__setattr__(self, "names", tuple(measurements.KIND_NAMES[self.kind]))

    @property
    def rows(self):
        """Rows of its measurement (its NIS's degrees of freedom)."""
        return len(self.names)

    @property
    def innovation_names(self):
        """The names of its innovation rows (``nu_<name>`` series)."""
        return self.names


def _told_sigma(section):
    """The velocity aids' sigma the filter is told [m/s]."""
    return section.filter_sigma_mps or section.sigma_mps


#: every aid a scenario can name: the built-ins in the order of ``scenario.aiding.AIDS``,
#: then the plug-ins in the order they registered
AIDS = {a.name: a for a in (
    AidType("gnss", GNSS_STREAM, aiding.GnssSection, aids.simulate_gnss,
            lambda sec, layout, rec, spec, dt: measurements.GnssPosition(layout, rec, spec.lever_arm),
            "m", measurements.GNSS_POSITION),
    AidType("speed_log", SPEED_LOG_STREAM, aiding.SpeedLogSection, aids.simulate_speed_log,
            lambda sec, layout, rec, spec, dt: measurements.SpeedLog(
                layout, rec, _told_sigma(sec), spec.lever_arm, dt),
            "mps", measurements.SPEED_LOG),
    AidType("dvl", DVL_STREAM, aiding.DvlSection, aids.simulate_dvl,
            lambda sec, layout, rec, spec, dt: measurements.DvlVelocity(
                layout, rec, _told_sigma(sec), spec.lever_arm, dt),
            "mps", measurements.DVL_VELOCITY),
)}


def register(aid: AidType):
    """Add a plug-in aid (see the module docstring): its name and stream its own (a stream
    below ``seeding.RESERVED_STREAMS`` is insbench's), its section an ``aiding.AidSection``;
    registering the same entry again (a module imported twice) changes nothing."""
    if AIDS.get(aid.name) == aid:
        return aid
    if aid.name in AIDS:
        raise ValueError(f"aid {aid.name!r}: the name is taken")
    if not isinstance(aid.stream, int) or aid.stream < RESERVED_STREAMS:
        raise ValueError(f"aid {aid.name!r}: stream {aid.stream!r}: expected an int >= "
                         f"{RESERVED_STREAMS} (the streams below are insbench's)")
    taken = {a.stream: a.name for a in AIDS.values()}
    if aid.stream in taken:
        raise ValueError(f"aid {aid.name!r}: stream {aid.stream} is {taken[aid.stream]!r}'s")
    if aid.kind is not None:
        raise ValueError(f"aid {aid.name!r}: a plug-in's model is asked through measure "
                         "(kind None); a compiled kind is a row of measurements.measure_into")
    if len(aid.names) < 1:
        raise ValueError(f"aid {aid.name!r}: name its innovation rows (names)")
    aiding.register_aid_section(aid.name, aid.section)
    AIDS[aid.name] = aid
    return aid
