"""The aids' registry against the scenario and the seeding: one entry per aid a scenario
can name, each with its own random stream, its model of its own kind, its units (the
plug-ins': ``test_aid_plugin.py``)."""

import numpy as np

from insbench.estimation import errormodel, measurements
from insbench.runs import seeding, worker
from insbench.runs.aid_registry import AIDS
from insbench.scenario import aiding
from insbench.sensors.imu_errors import ImuSpec


def test_one_entry_per_aid_the_scenario_names_in_its_order():
    """The built-ins first, in the schema's order, each entry's section the ``Aiding``
    field's; then any plug-in registered in this process (``test_aid_plugin``), its section
    the one the schema validates it with."""
    built_in = tuple(AIDS)[:len(aiding.AIDS)]
    assert built_in == aiding.AIDS
    for name in built_in:
        assert aiding.Aiding.model_fields[name].annotation.__args__[0] is AIDS[name].section
    for name in tuple(AIDS)[len(aiding.AIDS):]:
        assert aiding.AID_SECTIONS[name] is AIDS[name].section and AIDS[name].kind is None


def test_each_aid_has_its_own_stream():
    others = {seeding.IMU_STREAM, seeding.AIDING_STREAM, seeding.ENCODER_STREAM}
    streams = [a.stream for a in AIDS.values()]
    assert len(set(streams)) == len(streams) and not set(streams) & others
    assert max(streams[:len(aiding.AIDS)] + [seeding.ENCODER_STREAM]) < seeding.RESERVED_STREAMS


def test_each_entrys_model_is_of_its_kind_and_its_series_have_its_unit(tmp_path):
    """Each entry's model, made from its section's defaults on a tiny record, measures with
    the entry's kind, rows and innovation names; the worker's units of those series are the
    entry's."""
    layout = errormodel.StateLayout.from_spec(ImuSpec())
    for name in aiding.AIDS:
        aid = AIDS[name]
        section = aid.section()
        record = _record(aid, section.to_spec(0.0))
        model = aid.model(section, layout, record, section.to_spec(0.0), 0.01)
        assert model.kind == aid.kind and model.size == aid.rows == len(aid.innovation_names)
        assert measurements.innovation_names([model]) == aid.innovation_names
        assert {worker.series_unit(f"nu_{n}") for n in aid.innovation_names} == {aid.unit}


def _record(aid, spec):
    from insbench.truth.trajectory import MotionProfile, Trajectory
    traj = Trajectory(MotionProfile(lat=0.6))
    return aid.simulate(spec, traj, np.random.default_rng(0), 0.0, 10.0)
