"""The filter interface: the compiled shared-gain path against the same filter driven through
the interface, a third party's filter plugged in, outages, timing and the vertical channel."""

import numpy as np
import pytest

from insbench import scenario, units as u
from insbench.estimation import alignment, errormodel, filters, measurements
from insbench.estimation.filters import ErrorStateKF, TruthLinearisedKF, fed_back_mask
from insbench.ins import strapdown
from insbench.runs import run
from insbench.studies import study
from insbench.sensors import aids, imu_errors
from insbench.sensors.imu_errors import ImuSpec
from insbench.timing import Timing, whole
from insbench.truth import trajectory as truth_cols
from insbench.truth.motions import after_alignment
from insbench.truth.trajectory import MotionProfile, Trajectory, Turn

from conftest import LAT, table4_motions
from user_filters.minimal_filter import MinimalKF

#: biases and noise ten times the paper's spec, every error the filter can be told of
SPEC = ImuSpec.from_field_units(gyro_bias_dph=0.011, arw_dpsh=0.0011, accel_bias_ug=300,
                                vrw_ug_rthz=20)
#: a quarter-hour alignment at 20 Hz with position aiding and bias feedback: every branch
#: of the fine alignment (velocity and position models, sensor feedback into the IMU)
CONFIG = alignment.AlignmentConfig(duration=900.0, coarse=300.0, position_sigma=3.0,
                                   feedback_biases=True, filter_states=("b_g", "b_a"))
TIMING = Timing.for_alignment(CONFIG, 0.05, 10.0, 600.0)


def _batch(config=CONFIG, timing=TIMING, runs=3, seed=4, motion="stationary", spec=SPEC,
           errors=None, **kw):
    ss = np.random.SeedSequence(seed).spawn(runs)
    imu = [np.random.default_rng(s.spawn(2)[0]) for s in ss]
    aid = [np.random.default_rng(s.spawn(2)[1]) for s in ss]
    traj = Trajectory(after_alignment(table4_motions(LAT)[motion], config.duration))
    errors = imu_errors.draw(spec, imu) if errors is None else errors
    return run.align_and_navigate(traj, spec, errors, imu, aid, config, timing, workers=1, **kw)


class PlainKF(MinimalKF):
    """A third party's error-state filter written against the public interface alone (numpy,
    Joseph form: ``tests/user_filters/minimal_filter.py``), with no shared gains: driven epoch
    by epoch; it keeps the diagonal of P at every feedback."""

    def __init__(self, layout, P0, fed_back):
        super().__init__(layout, P0, fed_back)
        self.trace = []

    def feedback(self):
        out = super().feedback()
        self.trace.append(np.diag(self._P).copy())
        return out


@pytest.fixture(scope="module")
def compiled():
    """The truth-linearised ES-KF on the compiled path: its gains shared over the batch."""
    return _batch(filter_factory=TruthLinearisedKF)


def _assert_same_run(a, b, atol_phi):
    """Two runs of the same filter: the alignment's attitude errors (~1e-4 rad; a wrong sign,
    a missed feedback or a shifted noise draw changes them by their own size) and
    innovations, and the navigation errors after it (metres, m/s, rad) to atol_phi scaled
    by the Earth radius (position) and by g (velocity, over a Schuler period)."""
    np.testing.assert_allclose(a.align.phi, b.align.phi, rtol=0, atol=atol_phi)
    np.testing.assert_allclose(a.align.innovation, b.align.innovation, rtol=0,
                               atol=1e-6 * np.abs(a.align.innovation).max())
    ea, eb = a.errors(), b.errors()
    for key, scale in (("north", 6.4e6), ("east", 6.4e6), ("v_N", 10.0), ("v_E", 10.0),
                       ("phi", 1.0)):
        assert np.max(np.abs(ea[key])) > 100 * atol_phi * scale  # not compared at nothing
        np.testing.assert_allclose(ea[key], eb[key], rtol=0, atol=atol_phi * scale, err_msg=key)


def test_compiled_path_is_the_filter_driven_through_the_interface(compiled):
    """The compiled shared-gain loop does TruthLinearisedKF's predict/update/feedback
    arithmetic on x alone: driving TruthLinearisedKF objects through the interface (each
    computing its own P and K) gives the same runs, to rounding (BLAS summation order)."""
    driven = _batch(filter_factory=filters.driven(TruthLinearisedKF))
    assert np.max(np.abs(compiled.align.phi)) > 1e-5  # the errors compared are not nothing
    _assert_same_run(compiled, driven, atol_phi=1e-11)


def test_the_compiled_realizable_filter_is_the_filter_driven_through_the_interface():
    """The realizable ES-KF's compiled alignment (``navigator._align_estimate_kernel``: its own
    P per run, its model at its own INS by ``filters.model_at_estimate``) against the same
    ``ErrorStateKF`` driven through the interface (filterpy; ``Interval.model_at``): the same
    runs, to rounding (the Joseph update's order of operations), both phases."""
    own = _batch()
    driven = _batch(filter_factory=filters.driven(ErrorStateKF))
    assert np.max(np.abs(own.align.phi)) > 1e-5
    _assert_same_run(own, driven, atol_phi=1e-11)


def test_a_third_party_filter_plugs_in_through_the_interface(compiled):
    """PlainKF (numpy, no filterpy) behind the interface gives the same runs as insbench's
    filter, and its covariance after the last update equals the shared sequence's."""
    made = []

    def factory(layout, P0, fed_back):
        made.append(PlainKF(layout, P0, fed_back))
        return made[-1]
    res = _batch(filter_factory=factory)
    assert len(made) == 3 and made[0].layout.n == errormodel.N_NAV + 6
    _assert_same_run(compiled, res, atol_phi=1e-10)
    np.testing.assert_allclose(made[0].P, compiled.seq.P_f[-1], rtol=1e-8,
                               atol=1e-12 * np.abs(compiled.seq.P_f[-1]).max())


def test_feedback_reaches_the_imu_compensation():
    """With feedback_biases the estimated biases are subtracted from the IMU (the
    compensation at the end of the alignment holds them, the filter's bias states are reset
    at every feedback) and runs without feedback keep them in the filter and differ; the
    compensation holds the estimate).  For the realizable filter, whose model takes the
    increments less the biases it has not fed back, feeding them back or not is the same
    estimator up to the INS's own second-order drift within an interval: the attitudes at
    the end agree within 1e-8 rad (measured 9e-10; each is 1e-4); the truth-linearised
    filter's model ignores its own estimate, and the two differ by more than 1e-7 rad."""
    no_fb = alignment.AlignmentConfig(duration=900.0, coarse=300.0, position_sigma=3.0,
                                      filter_states=("b_g", "b_a"))
    for cls in (ErrorStateKF, TruthLinearisedKF):
        a = _batch(filter_factory=filters.driven(cls))
        b = _batch(config=no_fb, filter_factory=filters.driven(cls))
        lay = a.seq.layout_f
        assert np.all(b.align.x_minus[:, -1, lay["b_a"]] != 0.0) and np.all(b.align_comp == 0.0)
        assert np.all(a.align_comp != 0.0)
        d = np.max(np.abs(a.align.phi[:, -1] - b.align.phi[:, -1]))
        assert d < 1e-8 if cls is ErrorStateKF else d > 1e-7, (cls.__name__, d)


def test_outage_gives_no_measurement_and_the_filter_coasts():
    """An aid inside its outage returns None: no update (innovations NaN exactly there), the
    filter only predicts (its velocity variance grows through the window) and the next
    measurement pulls it back down as a direct measurement of it does: P R / (P + R) (the
    north velocity barely correlated with the east, R the reference's variance)."""
    lay = alignment.filter_layout(errormodel.StateLayout.from_spec(SPEC), CONFIG)[0]
    window = (400.0, 500.0)
    vel = measurements.ReferenceVelocity(lay, CONFIG.velocity_sigma, outages=[window])
    assert vel.measure(450.0, np.zeros(strapdown.N_STATE), np.zeros(len(truth_cols.TRUTH_COLUMNS)),
                       np.random.default_rng(0)) is None
    made = []

    def factory(layout, P0, fed_back):
        made.append(PlainKF(layout, P0, fed_back))
        return made[-1]
    res = _batch(filter_factory=factory, aids=[vel], runs=1)
    t = res.seq.t
    inside = (t >= window[0]) & (t < window[1])
    nu = res.align.innovation[0]
    assert np.all(np.isnan(nu[inside])) and np.all(np.isfinite(nu[~inside]))
    var_v = np.array(made[0].trace)[:, errormodel.DVN]
    k0, k1 = np.flatnonzero(inside)[[0, -1]]
    assert np.all(np.diff(var_v[k0:k1 + 1]) > 0)
    R = CONFIG.velocity_sigma**2
    assert var_v[k1 + 1] == pytest.approx(var_v[k1] * R / (var_v[k1] + R), rel=0.03)


def test_aids_need_a_filter_driven_through_the_interface():
    lay = alignment.filter_layout(errormodel.StateLayout.from_spec(SPEC), CONFIG)[0]
    with pytest.raises(ValueError, match="filter_factory"):
        _batch(aids=[measurements.ReferenceVelocity(lay, 0.01)])


def test_error_state_kf_checks_its_shapes():
    lay = errormodel.StateLayout.from_spec(ImuSpec())
    with pytest.raises(ValueError, match="9 states"):
        ErrorStateKF(lay, np.eye(8), fed_back_mask(lay))


# ------------------------------------------------------------------ timing

def test_whole_multiples():
    assert whole(3600.0, 0.01, "x") == 360_000
    assert whole(0.0, 0.1, "x", zero=True) == 0
    for bad in (3600.005, 0.0, -1.0):
        with pytest.raises(ValueError, match="x = .* must be a whole number of 0.01 s"):
            whole(bad, 0.01, "x")


def test_timing_counts_and_refusals():
    t = Timing.from_seconds(0.01, 60.0, 300.0, 1.0, 3600.0, 86400.0, 120.0)
    assert (t.out_every, t.coarse, t.block, t.n_updates, t.navigate, t.decimate) == (
        6000, 30_000, 100, 3300, 8_640_000, 2)
    assert t.align_samples * t.dt == pytest.approx(3600.0)
    with pytest.raises(ValueError, match="coarse window = 300.5 s"):
        Timing.from_seconds(0.01, 60.0, 300.5, 1.0, 3600.0, 60.0)
    with pytest.raises(ValueError, match="alignment duration = 3630 s .* output intervals"):
        Timing.from_seconds(0.01, 60.0, 300.0, 1.0, 3630.0, 60.0)
    with pytest.raises(ValueError, match="timing's alignment differs"):
        _batch(timing=Timing.from_seconds(0.05, 10.0, 300.0, 1.0, 1200.0, 60.0))


# ------------------------------------------------------------------ the vertical channel

SCENARIO = """name: vert
site: {lat_deg: 36.0}
errors: {preset: paper_section4, additional: {vrw_ug_rthz: 10}}
navigation: {duration_h: 2%s}
alignment: {duration_h: 0.25}
analysis: {covariance_step_s: 10}
"""


def test_vertical_channel_is_a_scenario_field():
    """``navigation.vertical_channel`` reaches the covariance: held, the height error has no
    dynamics (sigma 0); damped, velocity random walk drives it; the identity of a scenario
    that states the default equals the one that omits it."""
    held = scenario.loads(SCENARIO % "")
    same = scenario.loads(SCENARIO % ", vertical_channel: hold, vertical_tau_s: 100")
    damped = scenario.loads(SCENARIO % ", vertical_channel: damped, vertical_tau_s: 50")
    assert held.vertical() == strapdown.HOLD
    assert damped.vertical() == strapdown.VerticalChannel(strapdown.VERT_DAMPED, 50.0)
    assert held.sha256() == same.sha256() and held.run_identity() == same.run_identity()
    assert damped.sha256() != held.sha256()
    _, c_held, _ = study.covariance_trms(held)
    _, c_damped, _ = study.covariance_trms(damped)
    assert np.all(c_held.sigma["down"] == 0.0)
    assert c_damped.sigma["down"][-1] > 0.01
    with pytest.raises(scenario.ScenarioError, match="navigation.vertical_channel"):
        scenario.loads(SCENARIO % ", vertical_channel: damp")


def test_vertical_channel_reaches_the_integrator():
    """Held: the INS height is the reference height exactly; damped: a vertical accelerometer
    bias b moves it to the loop's equilibrium, |dh| = b tau^2 (k2 dh = b with k2 = 1/tau^2;
    the gravity gradient 2 g tau^2 / R is 3e-3 of it), settled after 60 tau."""
    b = 100 * u.UG
    spec = ImuSpec(accel=imu_errors.SensorSpec(bias=[0.0, 0.0, b]))
    errors = imu_errors.ImuErrors.fixed(1, b_a=[0.0, 0.0, b])
    cfg = alignment.AlignmentConfig(duration=900.0, coarse=300.0)
    timing = Timing.for_alignment(cfg, 0.05, 10.0, 1800.0)
    held = _batch(config=cfg, timing=timing, spec=spec, errors=errors, runs=1)
    damped = _batch(config=cfg, timing=timing, spec=spec, errors=errors, runs=1,
                    vertical=strapdown.VerticalChannel(strapdown.VERT_DAMPED, 30.0))
    assert np.all(held.nav[0, :, strapdown.O_H] == held.truth[:, truth_cols.H])
    dh = damped.nav[0, -1, strapdown.O_H] - damped.truth[-1, truth_cols.H]
    assert abs(dh) == pytest.approx(b * 30.0**2, rel=0.01)


@pytest.mark.parametrize("filter_class", [ErrorStateKF, TruthLinearisedKF])
def test_compiled_aided_navigation_is_the_filter_driven_through_the_interface(filter_class):
    """Aided navigation on the compiled path (``navigator._navigate_kernel``: ``filters.kf_predict``,
    ``kf_update``, ``model_at_estimate`` for the realizable filter and
    ``measurements.measure_into``) against the same class (filterpy)
    driven through the interface with the Python models, on the same runs: GNSS position
    and velocity, a speed log and a DVL, each with its lever arm, at different rates and with
    outages, on a ship turning at 10 kn.  The two differ only in the order of floating-point
    operations: states within 1e-6 m and 1e-12 rad, variances within 1e-9 relative."""
    # the ship makes way while aligning: the inertial coarse method (the analytic one assumes a
    # ship at rest and leaves 0.7 deg of heading error here, 13 times its sigma in P0: the
    # truth-linearised filter rides it out on its oracle, a filter linearised at its estimate
    # does not, and neither is then consistent: innovations 1.8 times their sigma)
    config = alignment.AlignmentConfig(duration=600.0, coarse=300.0, filter_states=("b_g", "b_a"),
                                       feedback_biases=True, method="inertial")
    timing = Timing.for_alignment(config, 0.05, 10.0, 1800.0)
    motion = after_alignment(MotionProfile(lat=LAT, speed=10 * u.KNOT, heading=0.3,
                                           heading_segments=(Turn(rate=0.2 * u.DEG, duration=900.0),)),
                             config.duration)
    traj = Trajectory(motion)
    t0, t1 = config.duration, config.duration + 1800.0
    gap = aids.Outages(((t0 + 300.0, t0 + 600.0),))
    gnss = aids.GnssSpec(rate_hz=1.0, velocity_sigma=0.05, lever_arm=(10.0, 1.0, -20.0), outages=gap)
    log = aids.SpeedLogSpec(rate_hz=0.5, lever_arm=(30.0, 0.0, 5.0))
    dvl = aids.DvlSpec(rate_hz=2.0, lever_arm=(-15.0, 0.5, 6.0), outages=aids.Outages(((t0, t0 + 900.0),)))
    rng = np.random.default_rng(9)
    recs = [(aids.simulate_gnss(gnss, traj, rng, t0, t1), aids.simulate_speed_log(log, traj, rng, t0, t1),
             aids.simulate_dvl(dvl, traj, rng, t0, t1)) for _ in range(2)]

    def models(r, lay):
        g, s, d = recs[r]
        return [measurements.GnssPosition(lay, g, gnss.lever_arm),
                measurements.GnssVelocity(lay, g, gnss.lever_arm, timing.dt),
                measurements.SpeedLog(lay, s, 0.05, log.lever_arm, timing.dt),
                measurements.DvlVelocity(lay, d, 0.01, dvl.lever_arm, timing.dt)]

    out = []
    for factory in (filter_class, filters.driven(filter_class)):
        ss = np.random.SeedSequence(5).spawn(2)
        imu = [np.random.default_rng(s.spawn(2)[0]) for s in ss]
        aid = [np.random.default_rng(s.spawn(2)[1]) for s in ss]
        out.append(run.align_and_navigate(traj, SPEC, imu_errors.draw(SPEC, imu), imu, aid, config,
                                          timing, workers=1, navigation_aids=models,
                                          navigation_interval=0.5, filter_factory=factory))
    compiled, driven = (o.errors() for o in out)
    for key in ("north", "east"):
        np.testing.assert_allclose(compiled[key], driven[key], rtol=0, atol=1e-6)
    np.testing.assert_allclose(compiled["phi"], driven["phi"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(out[0].nav_var, out[1].nav_var, rtol=1e-9)
    assert np.max(compiled["radial"]) < 20.0  # aided: metres, not the free-inertial drift
    # the innovations at the records, by aid: equal, and missing exactly in the outages
    nu = out[0].nav_innovation
    assert out[0].innovation_names == out[1].innovation_names == (
        "gnss_N", "gnss_E", "gnss_D", "gnss_vN", "gnss_vE", "gnss_vD", "speed_log", "dvl_x",
        "dvl_y", "dvl_z")
    np.testing.assert_allclose(nu, out[1].nav_innovation, rtol=0, atol=1e-9)
    # and what the consistency checks read: P of the judged states, each aid's NIS and
    # normalised innovation (the driven path takes S from the filter's own P)
    k = len(out[0].judged)
    assert out[0].judged_blocks == ("b_g", "b_a") and k == 13
    np.testing.assert_allclose(out[0].nav_x, out[1].nav_x, rtol=0, atol=1e-15)
    # the realizable filter's model depends on its INS, so the rounding of the two paths
    # feeds its model too: its fed-back biases agree to 1e-7 relative (the states above to
    # 1e-6 m of metres), the truth-linearised one's to 1e-9
    rtol = 1e-7 if filter_class is ErrorStateKF else 1e-9
    np.testing.assert_allclose(out[0].nav_comp, out[1].nav_comp, rtol=rtol, atol=1e-15)
    assert np.any(out[0].nav_comp != 0)  # the biases are fed back: the compensation moves
    Pc, Pd = (o.nav_P.reshape(o.nav_P.shape[:2] + (k, k)) for o in out)
    d = np.sqrt(np.einsum("rmii->rmi", Pd))
    scale = d[..., :, None] * d[..., None, :]  # as correlations: entries near cancellation too
    np.testing.assert_allclose(Pc / scale, Pd / scale, rtol=0, atol=1e-8)
    np.testing.assert_allclose(out[0].nav_nis, out[1].nav_nis, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(out[0].nav_nun, out[1].nav_nun, rtol=0, atol=1e-7)
    assert np.isfinite(out[0].nav_nis[:, -1]).all() and np.nanmean(out[0].nav_nis[..., 0]) > 0.5
    t = out[0].truth[:, 0]
    dvl_lost = (t < t0 + 900.0)
    assert np.all(np.isnan(nu[:, dvl_lost, 7:])) and np.all(np.isfinite(nu[:, ~dvl_lost, 7:]))
    gnss_out = (t >= t0 + 300.0) & (t < t0 + 600.0)
    assert np.all(np.isnan(nu[:, gnss_out, :6])) and np.all(np.isfinite(nu[:, 1:][:, ~gnss_out[1:], :6]))


def test_compiled_kf_twin_equals_filterpy():
    """``filters.kf_predict`` / ``kf_update`` against filterpy's KalmanFilter (Joseph form) on
    random matrices: x and P within 1e-12 relative."""
    from insbench.estimation import filters
    rng = np.random.default_rng(2)
    n, m = 12, 4
    A = rng.standard_normal((n, n))
    P0 = A @ A.T + np.eye(n)
    F = np.eye(n) + 0.1 * rng.standard_normal((n, n))
    Q = np.diag(rng.uniform(0.1, 1.0, n))
    H = rng.standard_normal((m, n))
    r = rng.uniform(0.5, 2.0, m)
    z = rng.standard_normal(m)
    kf = ErrorStateKF(errormodel.StateLayout((), n), P0, np.zeros(n, dtype=bool))
    kf.predict(F, Q)
    nu_ref = kf.update(z, H, np.diag(r))
    x, P = np.zeros(n), P0.copy()
    filters.kf_predict(x, P, F, Q)
    P_prior = P.copy()
    nu, S = filters.kf_update(x, P, z, H, r)
    np.testing.assert_allclose(S, H @ P_prior @ H.T + np.diag(r), rtol=1e-12)
    np.testing.assert_allclose(nu, nu_ref, rtol=1e-12)
    np.testing.assert_allclose(x, kf.x, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(P, kf.P, rtol=1e-12)


def test_a_long_gnss_aided_run_keeps_its_covariance_symmetric():
    """The run that broke the compiled ES-KF: the section-4 IMU at rest, GNSS at 1 Hz (1.5 m),
    2.5 h of aided navigation (run 4 of seed 42's 50 in ``test_aided._runs``).  Unsymmetrised,
    the antisymmetric part of P grew about twofold per 100 updates (P's correlations nearly
    singular: tilt and velocity at 1 - 1e-15) until S was not finite, 1.5 h in, and the run
    stopped with numpy's LinAlgError.  Now P is exactly symmetric at every record and the
    run ends on the truth within metres, as a 1.5 m GNSS holds it."""
    from conftest import AIDED_CONFIG as CONFIG
    spec = ImuSpec.from_field_units(gyro_bias_dph=0.0011, arw_dpsh=0.0011, accel_bias_ug=30)
    gnss = aids.GnssSpec(rate_hz=1.0, sigma_white=(1.5, 1.5, 1.5))
    hours = 2.5
    traj = Trajectory(after_alignment(MotionProfile(lat=LAT), CONFIG.duration))
    timing = Timing.for_alignment(CONFIG, 0.1, 60.0, hours * 3600.0)
    s = np.random.SeedSequence(42).spawn(50)[4]
    imu, aid, gps = (np.random.default_rng(s.spawn(3)[i]) for i in range(3))  # as _runs draws them
    rec = aids.simulate_gnss(gnss, traj, gps, CONFIG.duration, CONFIG.duration + hours * 3600.0)
    res = run.align_and_navigate(traj, spec, imu_errors.draw(spec, [imu]), [imu], [aid], CONFIG,
                                 timing, workers=1, navigation_interval=1.0,
                                 navigation_aids=lambda r, lay: [measurements.GnssPosition(lay, rec)])
    k = len(res.judged)
    P = res.nav_P.reshape(res.nav_P.shape[:2] + (k, k))
    assert np.array_equal(P, np.swapaxes(P, -1, -2))
    e = res.errors()
    assert np.all(np.isfinite(e["radial"])) and np.max(e["radial"][:, -60:]) < 10.0


def test_a_filter_whose_covariance_breaks_stops_with_a_numerical_failure_naming_the_run():
    """A GNSS record with one position that is not finite: the compiled ES-KF's state, then
    its S = H P H^T + R, stop being finite; the batch stops with ``NumericalHealthError``
    (the CLI's exit status 3, one line) naming the run and the interval, not with numpy's
    LinAlgError from inside the kernel."""
    from conftest import AIDED_CONFIG as CONFIG
    from insbench.estimation.covariance import NumericalHealthError
    spec = ImuSpec.from_field_units(gyro_bias_dph=0.0011, arw_dpsh=0.0011, accel_bias_ug=30)
    traj = Trajectory(after_alignment(MotionProfile(lat=LAT), CONFIG.duration))
    timing = Timing.for_alignment(CONFIG, 0.1, 60.0, 600.0)
    imu, aid, gps = (np.random.default_rng(i) for i in range(3))
    rec = aids.simulate_gnss(aids.GnssSpec(rate_hz=1.0), traj, gps, CONFIG.duration,
                             CONFIG.duration + 600.0)
    rec.lat[100] = np.inf
    with pytest.raises(NumericalHealthError, match=r"^run 0: the filter's covariance is no longer "
                       r"finite in navigation between t = \d+\.\d and \d+\.\d s"):
        run.align_and_navigate(traj, spec, imu_errors.draw(spec, [imu]), [imu], [aid], CONFIG,
                               timing, workers=1, navigation_interval=1.0,
                               navigation_aids=lambda r, lay: [measurements.GnssPosition(lay, rec)])


def test_the_compiled_path_is_one_property_the_class_declares():
    """``compiled`` decides compiled or driven, and only the class that declares it is
    compiled: a subclass of the ES-KF that changes its update is driven (its update is
    called), one that declares ``compiled = True`` again is not; a callable is driven."""
    class Tweaked(ErrorStateKF):
        calls = 0

        def update(self, z, H, R):
            Tweaked.calls += 1
            return super().update(z, H, R)

    class Declared(ErrorStateKF):
        compiled = True
    assert filters.runs_compiled(ErrorStateKF) and filters.runs_compiled(Declared)
    assert not filters.runs_compiled(Tweaked) and not filters.runs_compiled(MinimalKF)
    assert not filters.runs_compiled(filters.driven(ErrorStateKF))
    assert not filters.runs_compiled(lambda layout, P0, fed_back: ErrorStateKF(layout, P0, fed_back))
    _batch(filter_factory=Tweaked, runs=1)
    assert Tweaked.calls == TIMING.n_updates


def test_the_model_at_the_estimate_is_the_error_model_at_the_ins():
    """``filters.model_at_estimate`` (compiled: what ``eskf`` and ``Interval.model_at`` use)
    at the true state of a ship rolling 5 deg / 10 s and pitching 2 deg / 7 s at 10 kn, fed
    the exact increments of a 1 s interval at 100 Hz: the truth's model of that interval
    (``KinematicsStream`` sub-sampled at the IMU's 0.01 s, ``covariance.discretise``), F from
    one function (``errormodel.system_matrix_into``), with every sensor block and in each
    vertical mode, to 1e-6 of Phi's largest entry and 1e-6 relative in Q_d (the two take a
    sample's midpoint attitude by different first-order formulas: O(dtheta^2) = 3e-6 rad).
    The end's attitude with the mean increments instead (a naive reading) is off by more
    than 1e-3 of g dt in f_n x phi.  The filter's bias estimates that are not fed back
    correct the increments (x holding b_g, b_a gives the model of the increments less
    them)."""
    from insbench import attitude
    from insbench.estimation import covariance
    from insbench.truth.ideal_imu import TruthStream
    spec = ImuSpec.from_field_units(gyro_bias_dph=0.01, arw_dpsh=0.002, gyro_gm_dph=0.005,
                                    gyro_sf_ppm=5, gyro_misalignment_arcsec=3, accel_bias_ug=50,
                                    vrw_ug_rthz=10, accel_gm_ug=20, accel_sf_ppm=40,
                                    accel_misalignment_arcsec=5)
    layout = errormodel.StateLayout.from_spec(spec)
    assert layout.n == 9 + 3 * 6 + 2 * 6  # every block: the compiled model reads them all
    sea = truth_cols.SeaState(roll=(truth_cols.Sinusoid(5 * u.DEG, 10.0),),
                              pitch=(truth_cols.Sinusoid(2 * u.DEG, 7.0, 0.3),))
    traj = Trajectory(MotionProfile(lat=LAT, speed=10 * u.KNOT, heading=0.7, sea=sea))
    dt, n, t0 = 0.01, 100, 3.0
    stream = TruthStream(traj, dt)
    stream.next(int(round(t0 / dt)))
    dtheta, dv, truth = stream.next(n)

    def state(rec):
        C = truth_cols.Trajectory.records_dcm(rec[None])[0]
        return strapdown.initial_state(rec[truth_cols.LAT], rec[truth_cols.LON], rec[truth_cols.H],
                                       rec[truth_cols.VEL], attitude.dcm_to_quat(C))
    a, b = state(traj.at([t0])[0]), state(truth[-1])
    for mode in (strapdown.VERT_HOLD, strapdown.VERT_DAMPED, strapdown.VERT_FREE):
        vert = strapdown.VerticalChannel(mode, 300.0)
        interval = filters.Interval(t0 + 1.0, dt, None, None, a, b, dtheta, dv, layout, spec, vert, 0.0, 2.0)
        kin = errormodel.KinematicsStream(traj, 1.0, t_start=t0, sub_dt=dt).next(1)
        Phi_t, Qd_t, _ = covariance.discretise(layout, kin, spec, vert, "taylor")
        Phi, Qd = interval.model_at()
        np.testing.assert_allclose(Phi, Phi_t[0], rtol=0, atol=1e-6 * np.abs(Phi_t).max())
        np.testing.assert_allclose(Qd, 2.0 * Qd_t[0], rtol=0, atol=1e-6 * np.abs(Qd_t).max())
        # the naive reading: C_end times the mean specific force, in f_n x phi (F[VEL, ATT])
        f_naive = truth_cols.Trajectory.records_dcm(truth[-1:])[0] @ dv.sum(axis=0)
        assert np.abs(f_naive - kin.f_n[0]).max() > 1e-3 * 9.8
    # the biases it has not fed back correct the increments
    bias = np.zeros(layout.n)
    bias[layout["b_g"]], bias[layout["b_a"]] = [1e-6, -2e-6, 3e-6], [1e-3, 2e-3, -1e-3]
    interval = filters.Interval(t0 + 1.0, dt, None, None, a, b, dtheta, dv, layout, spec, strapdown.HOLD, 0.0)
    less = filters.Interval(t0 + 1.0, dt, None, None, a, b, dtheta - bias[layout["b_g"]] * dt,
                            dv - bias[layout["b_a"]] * dt, layout, spec, strapdown.HOLD, 0.0)
    np.testing.assert_allclose(interval.model_at(x=bias)[0], less.model_at()[0], rtol=0, atol=1e-14)
    assert np.abs(interval.model_at(x=bias)[0] - interval.model_at()[0]).max() > 1e-6


def test_each_filter_says_where_its_model_is_evaluated():
    """``filters.linearisation``: the realizable ES-KF at its estimate, the truth-linearised
    one along the truth, the EKF (it overrides propagate) at its estimate, a user's class that
    implements predict alone along the truth (it is handed the truth's Phi), one that declares
    it as it declares; a callable cannot be told.  The names resolve to the classes."""
    from insbench.estimation import ekf
    from insbench.runs import filter_choice

    class Declared(MinimalKF):
        linearisation = filters.AT_ESTIMATE
    assert filters.linearisation(ErrorStateKF) == filters.AT_ESTIMATE
    assert filters.linearisation(TruthLinearisedKF) == filters.ALONG_TRUTH
    assert filters.linearisation(ekf.TotalStateEKF) == filters.AT_ESTIMATE
    assert filters.linearisation(MinimalKF) == filters.ALONG_TRUTH
    assert filters.linearisation(Declared) == filters.AT_ESTIMATE
    assert filters.linearisation(filters.driven(ErrorStateKF)) is None
    assert [filter_choice.factory(n) for n in ("eskf", "eskf_truth", "ekf")] == [
        ErrorStateKF, TruthLinearisedKF, ekf.TotalStateEKF]
    assert TruthLinearisedKF.shares_gains and not ErrorStateKF.shares_gains
