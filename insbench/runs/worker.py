"""A worker's task: simulate a batch of a scenario's runs and return (or save) their arrays.

The arrays are what a batch file holds (``storage``): per run the decimated error
histories of ``SERIES``, the track, the fine alignment's attitude errors every
``ALIGN_EVERY`` updates, the TRMS and the drawn sensor constants.
"""

from pathlib import Path

import numpy as np

from insbench import earth, units as u
from insbench.analysis import consistency, metrics
from insbench.estimation import errormodel
from insbench.ins import strapdown
from insbench.runs import filter_choice, filter_contract, run as run_mod, storage
from insbench.runs.aid_registry import AIDS
from insbench.runs.seeding import ENCODER_STREAM, GRAVITY_STREAM, purpose_stream, run_streams
from insbench.scenario import Scenario
from insbench.sensors import aids, imu_errors
from insbench.truth import trajectory

SERIES = ("north", "east", "radial", "v_N", "v_E", "phi_N", "phi_E", "phi_D")
#: and, for an aided scenario, the filter's own 1-sigma of the north and east errors [m]
FILTER_SERIES = ("sigma_north", "sigma_east")
#: the body axes of a bias block's series (``bias_series``)
BIAS_AXES = ("x", "y", "z")
#: a bias block's SI unit in a series name: gyro [rad/s], accelerometer [m/s^2]
BIAS_UNIT = {"b_g": "radps", "b_a": "mps2"}


def series_unit(name):
    """The SI unit of a stored series, as it goes into a column name (``north_m``):
    "m" (position errors, the filter's sigma), "mps" (velocity errors), "rad" (attitude
    errors), an aid's innovations ``nu_<row>`` its registry entry's unit
    (``aid_registry``), "" (NEES, NIS and normalised innovations: no unit)."""
    if name.startswith(("nees_", "nis_", "nun_")):
        return ""
    for block, unit in BIAS_UNIT.items():
        if name.startswith((f"bias_{block}_", f"sigma_{block}_")):
            return unit
    if name in ("north", "east", "radial") or name in FILTER_SERIES:
        return "m"
    if name.startswith("phi_"):
        return "rad"
    if name.startswith("v_"):
        return "mps"
    for aid in AIDS.values():
        if name.startswith("nu_") and name[3:] in aid.innovation_names:
            return aid.unit
    raise KeyError(f"no unit for the series {name!r}")
ALIGN_EVERY = 10  # alignment updates between stored attitude errors


def run_batch(scenario_json, run_ids, threads=1, chunk_s=600.0):
    """Simulate the runs ``run_ids`` of a scenario (given as JSON); returns a dict of arrays.

    The numbers do not depend on ``threads`` or ``chunk_s`` (the integration chunk)."""
    sc = Scenario.model_validate_json(scenario_json)
    traj, spec, config = sc.trajectory(), sc.imu_spec(), sc.alignment_config()
    streams = [run_streams(sc.analysis.seed, i) for i in run_ids]
    imu = [s[0] for s in streams]
    aid = [s[1] for s in streams]
    errors = imu_errors.draw(spec, imu)
    timing = sc.timing()
    aided = {}
    if sc.aiding is not None:
        aided = dict(navigation_aids=aid_models(sc, traj, run_ids),
                     navigation_interval=sc.aiding.interval_s)
    res = run_mod.align_and_navigate(traj, spec, errors, imu, aid, config, timing, sc.vertical(),
                                     workers=threads, chunk_s=chunk_s, run_ids=run_ids,
                                     filter_factory=filter_choice.factory(sc.filter_name),
                                     contract=filter_contract.Contract(sc.filter_name,
                                                                       sc.filter_time_limit_s),
                                     tuning=sc.tuning(), table=sc.table_schedule(),
                                     gravity_rngs=[purpose_stream(sc.analysis.seed, i, GRAVITY_STREAM)
                                                   for i in run_ids], **aided)
    e = res.errors(encoder_readings(sc, res.truth[:, trajectory.T], run_ids))
    every = timing.decimate
    phi = e["phi"]
    hist = dict(north=e["north"], east=e["east"], radial=e["radial"], v_N=e["v_N"], v_E=e["v_E"],
                phi_N=phi[..., 0], phi_E=phi[..., 1], phi_D=phi[..., 2])
    if res.nav_var is not None:
        lat, h = res.truth[:, trajectory.LAT], res.truth[:, trajectory.H]
        R_N, R_E = earth.radii(lat)
        hist["sigma_north"] = np.sqrt(res.nav_var[..., errormodel.DLAT]) * (R_N + h)
        hist["sigma_east"] = np.sqrt(res.nav_var[..., errormodel.DLON]) * (R_E + h) * np.cos(lat)
    if res.nav_innovation is not None:
        for i, name in enumerate(res.innovation_names):
            hist[f"nu_{name}"] = res.nav_innovation[..., i]
        for a, name in enumerate(sc.aiding.present()):
            hist[f"nis_{name}"] = res.nav_nis[..., a]
            hist[f"nun_{name}"] = res.nav_nun[..., a]
        hist["P_judged"] = res.nav_P
        hist["x_judged"], hist["comp"] = res.nav_x, res.nav_comp
        hist |= _bias_histories(sc, res, errors)
        lat, h = res.truth[:, trajectory.LAT], res.truth[:, trajectory.H]
        e_j = np.stack([hist["north"], hist["east"], hist["v_N"], hist["v_E"], phi[..., 0],
                        phi[..., 1], phi[..., 2]], axis=-1)
        P_m = consistency.to_metres(res.nav_P, lat, h)[..., :7, :7]
        for name, i in nees_sub_states():
            hist[f"nees_{name}"] = consistency.nees(
                e_j[..., i].reshape(-1, len(i)),
                P_m[..., i[:, None], i].reshape((-1, len(i), len(i)))).reshape(e_j.shape[:2])
    hist["lat"], hist["lon"] = res.nav[..., strapdown.O_LAT], res.nav[..., strapdown.O_LON]
    out = {k: np.ascontiguousarray(v[:, ::every]) for k, v in hist.items()}
    out["t"] = res.truth[::every, trajectory.T] - config.duration
    out["truth_lat"], out["truth_lon"] = res.truth[::every, trajectory.LAT], res.truth[::every, trajectory.LON]
    # the fine alignment's attitude errors, every ALIGN_EVERY updates
    out["align_t"] = res.seq.t[ALIGN_EVERY - 1::ALIGN_EVERY]
    out["align_phi"] = np.ascontiguousarray(res.align.phi[:, ALIGN_EVERY - 1::ALIGN_EVERY])
    out["run"] = np.asarray(run_ids, dtype=np.int64)
    # which bias blocks the judged states hold after the navigation errors, and the filter at
    # the end of the alignment (the consistency checks')
    out["judged_blocks"] = np.array([errormodel.JUDGED_BLOCKS.index(b) for b in res.judged_blocks],
                                    dtype=np.int64)
    out["align_x_judged"] = res.align_x
    out["align_P_judged"] = res.align_P.reshape(len(run_ids), -1)
    out["align_comp"] = res.align_comp
    out["trms"] = metrics.trms(e["north"], e["east"])
    out["final_radial"] = e["radial"][:, -1]
    out["max_radial"] = e["radial"].max(axis=1)
    # the run's drawn sensor constants, for analyses conditioned on them
    out["b_g"], out["b_a"] = errors.b_g, errors.b_a
    out["K_g"], out["K_a"] = errors.K_g, errors.K_a
    return out


def encoder_readings(sc: Scenario, t, run_ids):
    """The table angles (runs, m, 2) [rad] the runs' encoders read at the record times t (m,)
    [s] (each run's own stream, ``seeding.ENCODER_STREAM``), when the scenario reports the
    ship's attitude through them; else None (no table, or ``attitude: imu``)."""
    table = sc.table_schedule()
    if table is None or not sc.turntable.readout().ship:
        return None
    readout = sc.turntable.readout()
    return np.stack([readout.read(table, t, purpose_stream(sc.analysis.seed, i, ENCODER_STREAM))
                     for i in run_ids])


def nees_sub_states():
    """[(name, indices into ``errormodel.JUDGED``)]: the navigation errors whose NEES the
    batch files hold per run and record, ``nees_<name>``: all of them ("navigation"), then
    each of ``errormodel.JUDGED_SUB_STATES``."""
    J = errormodel.JUDGED
    return [("navigation", np.arange(len(J)))] + [
        (name, np.array([J.index(i) for i in idx])) for name, idx in errormodel.JUDGED_SUB_STATES]


def bias_blocks(sc: Scenario):
    """The bias blocks (``errormodel.JUDGED_BLOCKS``) an aided study's filter estimates: those
    with a non-zero sigma in the scenario's errors and in its ``alignment.filter_states``,
    in that order (the judged states after the navigation errors)."""
    layout = errormodel.StateLayout.from_spec(sc.imu_spec())
    return tuple(b for b in errormodel.JUDGED_BLOCKS if b in layout and b in sc.alignment.filter_states)


def bias_series(sc: Scenario):
    """The series of each estimated bias (``bias_blocks``) per body axis: ``bias_<block>_<axis>``
    the filter's estimate minus the truth (the bias left after the compensation, as the
    consistency checks take it: ``studies.check.estimation_errors``) and ``sigma_<block>_<axis>``
    the filter's 1 sigma of it, in SI (``BIAS_UNIT``)."""
    return tuple(f"{kind}_{b}_{a}" for b in bias_blocks(sc) for kind in ("bias", "sigma") for a in BIAS_AXES)


def bias_errors(x_bias, comp, b_g, b_a, blocks):
    """(N, m, 3 B): the filter's estimate minus the truth of its bias states: x_bias (N, m, 3 B)
    the estimates of ``blocks`` (B of ``errormodel.JUDGED_BLOCKS``, in order), comp (N, m, 6)
    the IMU compensation [gyro, accel], b_g, b_a (N, 3) the drawn biases.  The true bias
    state is the bias left after the compensation, b - comp."""
    e = np.empty(x_bias.shape)
    for i, name in enumerate(blocks):
        s, true = (0, b_g) if name == "b_g" else (1, b_a)
        sl = slice(3 * i, 3 * i + 3)
        e[..., sl] = x_bias[..., sl] - (true[:, None, :] - comp[..., 3 * s:3 * s + 3])
    return e


def _bias_histories(sc, res, errors):
    """{``bias_series`` name: (runs, m)} of an aided batch's records: ``bias_errors`` of the
    bias slots, and the square root of their variances in the judged covariance."""
    blocks = bias_blocks(sc)
    if tuple(res.judged_blocks) != blocks:  # the layout the filter was given is the scenario's
        raise RuntimeError(f"the filter's bias blocks {res.judged_blocks} are not the scenario's {blocks}")
    k, n = res.nav_x.shape[-1], len(errormodel.JUDGED)
    e = bias_errors(res.nav_x[..., n:], res.nav_comp, errors.b_g, errors.b_a, blocks)
    var = np.diagonal(res.nav_P.reshape(res.nav_P.shape[:2] + (k, k)), axis1=-2, axis2=-1)[..., n:]
    names = [(b, a) for b in blocks for a in BIAS_AXES]
    return ({f"bias_{b}_{a}": e[..., i] for i, (b, a) in enumerate(names)}
            | {f"sigma_{b}_{a}": np.sqrt(var[..., i]) for i, (b, a) in enumerate(names)})


def aid_rows(name):
    """Rows of the aid's measurement (its NIS's degrees of freedom)."""
    return AIDS[name].rows


def aided_series(sc: Scenario):
    """The series an aided scenario's batch files hold beside ``SERIES``: the filter's sigma
    (``FILTER_SERIES``), each aid's innovation at the records, ``nu_<row>`` (units of the
    aid's z: m, m/s; NaN where the aid gave nothing), and per aid its NIS ``nis_<aid>`` and
    first innovation row over sqrt(S) ``nun_<aid>``, in the order of ``aiding.AIDS``.  (The
    batch files also hold ``P_judged``, ``x_judged`` and ``comp``: the filter's covariance and
    estimate of the judged states, ``errormodel.judged_states``, and the IMU compensation), and
    ``nees_<name>``: each run's NEES of those errors, and of each sub-state
    (``nees_sub_states``), at each record); last, each estimated bias's error and the
    filter's sigma of it (``bias_series``)."""
    if sc.aiding is None:
        return ()
    return (FILTER_SERIES + tuple(f"nu_{n}" for name in sc.aiding.present()
                                  for n in AIDS[name].innovation_names)
            + tuple(f"{s}_{name}" for s in ("nis", "nun") for name in sc.aiding.present())
            + tuple(f"nees_{name}" for name, _ in nees_sub_states()) + bias_series(sc))


def aid_models(sc, traj, run_ids):
    """navigation_aids for ``run.align_and_navigate``: each run's record of every aid of the
    scenario (its own stream per run and aid, ``aid_registry``) over the navigation phase, as
    measurement models in the order of ``aiding.AIDS``."""
    t_nav = sc.alignment.duration_h * u.HOUR
    made = []
    for name, sec in sc.aiding.present().items():
        aid = AIDS[name]
        spec = sec.to_spec(t_nav)
        at = aids.truth_at_epochs(spec.rate_hz, traj, t_nav, t_nav + sc.navigate_s)
        records = [aid.simulate(spec, traj, purpose_stream(sc.analysis.seed, i, aid.stream), t_nav,
                                t_nav + sc.navigate_s, at) for i in run_ids]
        made.append((sec, spec, records, aid.model))
    return lambda r, layout: [model(sec, layout, records[r], spec, sc.dt)
                              for sec, spec, records, model in made]


def run_and_save(scenario_json, run_ids, out, ident):
    """A local worker's task: simulate the runs and save their batch file itself, so that
    only the run ids travel back to the main process (whose memory then holds no batch)."""
    storage.save_batch(Path(out), run_batch(scenario_json, run_ids), ident)
    return run_ids
