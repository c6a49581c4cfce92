"""The gravity field as an error source (``truth.gravity`` in the truth, ``errormodel``'s
gravity states in the covariance): closed forms, the increments' sign, the covariance
against the Monte-Carlo for a moving ship in a random field, the compensation, the
budget's gravity shares and the refusals of a grid file."""

import json

import numpy as np
import pytest
import yaml

from conftest import ROOT, cli_in_process
from insbench import earth, scenario, units
from insbench.earth import OMEGA_IE
from insbench.ins import pipeline
from insbench.runs import run as run_mod, worker
from insbench.studies.budget import scenario_budget
from insbench.sensors.imu_errors import ImuErrors, ImuSpec, SensorSpec
from insbench.truth import gravity
from insbench.truth.ideal_imu import TruthStream

XI, ETA = 10.0 * units.ARCSEC, -4.0 * units.ARCSEC


def _row(name, **changes):
    sc = scenario.load(ROOT / f"scenarios/table4/{name}.yaml")
    return sc.model_copy(update=changes)


@pytest.fixture(scope="module")
def stationary():
    sc = _row("row1_stationary")
    return sc.trajectory(), sc.alignment_config()


@pytest.mark.parametrize("align", ["filter", "none"])
def test_a_constant_dov_is_an_accelerometer_bias_in_the_covariance(stationary, align):
    """At rest at heading 0 (body = N, E, D) a deflection (xi, eta) is, to the INS, the
    accelerometer errors (gamma xi, gamma eta) in n: the covariance of a constant field (a
    deterministic residual, unit amplitude) must equal that of accelerometer biases with
    those sigmas on x and y, to 1e-9 of the largest variance, through the alignment filter
    (which levels on the field) and without one.  They are carried by different states and
    couplings, so a wrong sign in one coupling only or a lost factor fails it."""
    traj, config = stationary
    gam = earth.gravity(traj.lat0, 0.0)
    # the same white noise in both, so that neither covariance is of rank one (a lone
    # constant source: its round-off fails the positive semi-definiteness check)
    gyro = SensorSpec(noise=0.001 * units.DPSH)
    for xi, eta in ((XI, 0.0), (0.0, ETA)):
        accel = SensorSpec(noise=5.0 * units.UG_PER_RTHZ)
        spec_a = ImuSpec(gyro=gyro, accel=SensorSpec(noise=accel.noise, bias=[gam * abs(xi), gam * abs(eta), 0.0]))
        spec_g = ImuSpec(gyro=gyro, accel=accel, gravity=gravity.GravityField(
            constant=gravity.deflection_disturbance(xi, eta, 0.0, gam)))
        a = run_mod.covariance_run(traj, spec_a, config, 6 * 3600.0, step=10.0, align=align)[0]
        g = run_mod.covariance_run(traj, spec_g, config, 6 * 3600.0, step=10.0, align=align)[0]
        assert "grav_det" in g.layout.names
        np.testing.assert_allclose(g.horizontal_ms, a.horizontal_ms, rtol=0,
                                   atol=1e-9 * a.horizontal_ms.max())


def test_an_unaligned_dov_gives_a_bounded_schuler_error_of_r_xi(stationary):
    """Without alignment (an INS aligned where there was no deflection) a constant xi
    drives the Schuler loop: the error is R xi (1 - cos omega_s t), 2 R xi at half a Schuler
    period (R the geometric mean radius).  The closed form leaves out the Earth rate's
    coupling, whose first order turns the error's direction (Foucault) but not its size: the
    radial error must match within 2 (Omega / omega_s)^2 = 0.7 %."""
    traj, config = stationary
    gam = earth.gravity(traj.lat0, 0.0)
    R = np.sqrt(np.prod(earth.radii(traj.lat0)))
    w_s = np.sqrt(gam / R)
    for xi, eta in ((XI, 0.0), (0.0, XI)):
        spec = ImuSpec(gravity=gravity.GravityField(constant=gravity.deflection_disturbance(xi, eta, 0.0, gam)))
        res = run_mod.covariance_run(traj, spec, config, 2 * 3600.0, step=10.0, align="none")[0]
        t = res.t - res.t[0]
        k = int(np.argmin(abs(t - np.pi / w_s)))
        assert abs(t[k] - np.pi / w_s) <= 5.0
        radial = np.sqrt(res.horizontal_ms[k])
        assert radial == pytest.approx(2 * R * XI, rel=2 * (OMEGA_IE / w_s) ** 2)


def test_the_field_enters_the_increments_with_the_plumb_lines_sign():
    """A ship at rest, level, heading 0: the plumb line south of the normal (xi > 0) tips
    gravity south, so the specific force the IMU senses (-g, up) leans north: its x
    accelerometer gets +gamma xi, y +gamma eta (the line west for eta > 0), and a stronger
    gravity (anomaly > 0) pushes z (down) by -Delta g: the increments over a sample are these
    times dt, and 0 where there is no field."""
    from insbench.truth.motions import after_alignment
    from insbench.truth.trajectory import MotionProfile, Trajectory
    traj = Trajectory(after_alignment(MotionProfile(lat=36.0 * units.DEG), 0.0))
    gam = earth.gravity(traj.lat0, 0.0)
    dg = 30.0 * units.MGAL
    field = gravity.GravityField(constant=gravity.deflection_disturbance(XI, ETA, dg, gam))
    along = gravity.AlongTrack(field, traj, 100.0, [])
    ts = TruthStream(traj, 0.01, frames=True)
    dtheta, dv, _, frames = ts.next_with_frames(50)
    batch = pipeline.Batch(traj, ImuErrors.fixed(1), [np.random.default_rng(0)], 0.01, gravity=along)
    extra = batch.true_dv(0, dv, 0, frames) - dv
    np.testing.assert_allclose(extra, np.broadcast_to([gam * XI * 0.01, gam * ETA * 0.01, -dg * 0.01], (50, 3)),
                               rtol=1e-9, atol=1e-18)


def _scenario_file(tmp_path, sc, name, gravity_section, runs, hours, rate=20.0, align_h=None, **analysis):
    """``sc`` as a file: named, at ``rate`` [Hz], navigating ``hours``, aligning ``align_h``
    (default the scenario's), with ``runs`` and the ``analysis`` settings and the field."""
    d = sc.model_dump(mode="json")
    d["name"] = name
    d["imu"]["rate_hz"] = rate
    d["navigation"]["duration_h"] = hours
    if align_h is not None:
        d["alignment"]["duration_h"] = align_h
    d["analysis"].update(runs=runs, **analysis)
    d["gravity"] = gravity_section
    d["outputs"]["dir"] = str(tmp_path / name)
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(d))
    return path


def _perfect(name):
    sc = _row(name)
    return sc.model_copy(update={"errors": sc.errors.model_copy(update={"preset": None, "section4": scenario.schema.ErrorTerms()})})


def _summary(tmp_path, path):
    done = cli_in_process("run", path, "--quiet", "--no-recording", "--workers", "1")
    assert done.returncode == 0, done.stderr
    name = yaml.safe_load(path.read_text())["name"]
    return json.loads((tmp_path / name / "summary.json").read_text())["trms_nmi"]


def test_a_random_field_on_a_moving_ship_covariance_against_monte_carlo(tmp_path):
    """Table 4 row 4 (10 kn, turning 360 deg a day, aligned underway) with a perfect IMU in
    a third-order Gauss-Markov field (10 arcsec, 25 mGal, 20 km: about an hour's correlation
    at 10 kn), 4 h: the Monte-Carlo's TRMS must lie within 3 of its standard errors of the
    covariance's (two-sided 0.3 % for a true model), and that band is within 10 %: 200
    runs give a standard error of about 3 % (measured 2.4 % at 400 runs)."""
    path = _scenario_file(tmp_path, _perfect("row4_10kn_turn_360_per_24h"), "field",
                          {"model": "gauss_markov3", "dov_sigma_arcsec": 10.0, "anomaly_sigma_mgal": 25.0,
                           "correlation_km": 20.0}, runs=200, hours=4.0, rate=10.0, seed=11,
                          batch_runs=100)
    trms = _summary(tmp_path, path)
    se = trms["monte_carlo_stderr"]
    assert 3 * se <= 0.10 * trms["covariance"]
    assert abs(trms["monte_carlo"] - trms["covariance"]) <= 3 * se, trms


def test_a_constant_dov_at_rest_covariance_against_monte_carlo(stationary):
    """At rest, a perfect IMU in a constant field (10, -4 arcsec) against the same
    deflection as a known accelerometer bias (body = N, E, D): one run each (the field is
    deterministic; the alignment reference's noise is the only randomness, and small), 6 h.
    The field's Monte-Carlo TRMS must match its covariance's as closely as the bias's own
    does (the covariance linearises the alignment and the navigation the same way for
    both: measured 0.15 % for the bias, 0.16 % for the field): each gap below 0.5 % and
    the two within 0.1 % of each other; and the alignment levels on the plumb line."""
    from insbench.analysis import metrics
    from insbench.timing import Timing
    traj, config = stationary
    gam = earth.gravity(traj.lat0, 0.0)
    b = np.array([gam * XI, gam * ETA, 0.0])
    timing = Timing.for_alignment(config, 0.05, 60.0, 6 * 3600.0)
    gaps, tilts = [], []
    for spec, errors in ((ImuSpec(accel=SensorSpec(bias=np.abs(b))), ImuErrors.fixed(1, b_a=b)),
                         (ImuSpec(gravity=gravity.GravityField(
                             constant=gravity.deflection_disturbance(XI, ETA, 0.0, gam))), ImuErrors.fixed(1))):
        res = run_mod.align_and_navigate(traj, spec, errors, [np.random.default_rng(1)],
                                         [np.random.default_rng(2)], config, timing,
                                         gravity_rngs=[np.random.default_rng(3)])
        e = res.errors()
        tilts.append(res.align.phi[0, -1, :2])
        mc = metrics.trms(e["north"], e["east"])[0]
        cres, seq = run_mod.covariance_run(traj, spec, config, 6 * 3600.0, step=10.0)
        gaps.append(mc / cres.trms - 1.0)
    assert max(abs(g) for g in gaps) < 5e-3, gaps
    assert abs(gaps[1] - gaps[0]) < 1e-3, gaps
    # the levelling absorbs the field: the INS levels on the plumb line, phi_N = eta and
    # phi_E = -xi (the coarse equilibrium phi_N = e_a,E / g, phi_E = -e_a,N / g with the
    # field's e_a = (gamma xi, gamma eta)); the fine alignment's gyrocompassing moves phi_N off
    # it through the Earth rate (-Omega sin L phi_E drives phi_N: 7 % of eta here), which the
    # covariance predicts: the field's deterministic response in the tilt is the tilt's
    # covariance with the field's unit amplitude, and the run's tilt must be it to the
    # reference noise's 2e-7 rad
    np.testing.assert_allclose(tilts[1], [ETA, -XI], rtol=0.1)
    det = cres.layout["grav_det"].start
    np.testing.assert_allclose(tilts[1], seq.P_end[6:8, det], rtol=0, atol=2e-7)


def _errors(tmp_path, sc, name, section, runs=4, hours=3.0):
    path = _scenario_file(tmp_path, sc, name, section, runs=runs, hours=hours)
    s = scenario.load(path)
    out = worker.run_batch(s.model_dump_json(), list(range(runs)), threads=2)
    return np.stack([out["north"], out["east"]]), s


def test_a_residual_fraction_scales_the_fields_errors(tmp_path):
    """The INS that models 1 - f of the field feels f of it: with the same runs (seeds),
    the errors the field adds (against the same runs without a field) scale by f = 0.25
    to the INS's nonlinearity (1e-4 of them), and the covariance's gravity shares by f^2
    exactly (1e-9)."""
    base = _perfect("row4_10kn_turn_360_per_24h")
    field = {"model": "gauss_markov3", "dov_sigma_arcsec": 10.0, "correlation_km": 20.0}
    e0, _ = _errors(tmp_path, base, "none", None)
    e1, s1 = _errors(tmp_path, base, "full", field)
    eq, sq = _errors(tmp_path, base, "quarter", {**field, "compensation": {"residual_fraction": 0.25}})
    scale = np.abs(e1 - e0).max()
    assert scale > 50.0  # the field matters here (metres)
    np.testing.assert_allclose(eq - e0, 0.25 * (e1 - e0), rtol=0, atol=1e-4 * scale)
    shares = {}
    for s, key in ((s1, "full"), (sq, "quarter")):
        b = scenario_budget(s)
        shares[key] = {n: v for n, v in zip(b.names, b.trms2) if n.startswith("gravity")}
    assert set(shares["full"]) == {"gravity dov north", "gravity dov east"}
    for n in shares["full"]:
        assert shares["quarter"][n] == pytest.approx(0.0625 * shares["full"][n], rel=1e-9)


def _grid(path, lats, lons, xi=lambda la, lo: 3.0 * (la - 36.0) + 2.0 * (lo - 127.0)):
    rows = [",".join(gravity.GRID_COLUMNS)]
    rows += [f"{la},{lo},{xi(la, lo)},{-xi(la, lo) / 2},{5 * xi(la, lo)}" for la in lats for lo in lons]
    path.write_text("\n".join(rows) + "\n")
    return path


def test_a_grid_compensated_by_itself_leaves_the_ins_as_without_a_field(tmp_path):
    """The truth from a grid and the INS compensating with the same grid: the residual is
    zero everywhere, so every run's errors equal those of the runs without a field, bit
    for bit; the same grid uncompensated moves them."""
    g = _grid(tmp_path / "g.csv", [35.5, 36.0, 36.5, 37.0], [126.5, 127.0, 127.5])
    base = _perfect("row4_10kn_turn_360_per_24h")
    e0, _ = _errors(tmp_path, base, "plain", None, runs=2, hours=2.0)
    ec, _ = _errors(tmp_path, base, "compensated", {"model": "grid", "file": str(g),
                                                     "compensation": {"file": str(g)}}, runs=2, hours=2.0)
    eg, _ = _errors(tmp_path, base, "grid", {"model": "grid", "file": str(g)}, runs=2, hours=2.0)
    np.testing.assert_array_equal(ec, e0)
    assert np.abs(eg - e0).max() > 1.0


def test_the_budget_names_the_fields_sources_and_they_add_up(tmp_path):
    """A moving ship with the paper's errors in a random field: the budget's sources
    include ``gravity dov north`` and ``gravity dov east`` (the anomaly has no share with
    the vertical channel held: it is not listed when its sigma is zero) and the shares'
    TRMS^2 add up to the covariance's."""
    sc = _row("row4_10kn_turn_360_per_24h")
    path = _scenario_file(tmp_path, sc, "budget", {"model": "gauss_markov3", "dov_sigma_arcsec": 5.0,
                                                   "correlation_km": 40.0}, runs=2, hours=3.0)
    s = scenario.load(path)
    b = scenario_budget(s)
    cres, _ = run_mod.covariance_run(s.trajectory(), s.imu_spec(), s.alignment_config(), s.navigate_s,
                                     step=s.analysis.covariance_step_s)
    assert {"gravity dov north", "gravity dov east"} <= set(b.names)
    assert np.sum(b.trms2) == pytest.approx(cres.trms ** 2, rel=1e-9)


@pytest.mark.parametrize("case, expected", [
    ("header", "line 1: expected the header"),
    ("outside", "does not cover the track"),
    ("missing", "cannot read"),
])
def test_a_bad_grid_is_one_line_and_exit_2(tmp_path, case, expected):
    """A grid file that is malformed, does not cover the track or is not there: ``insbench
    validate`` (and every command) says so in one line naming the field, exit 2."""
    g = tmp_path / "g.csv"
    if case == "header":
        g.write_text("lat,lon\n1,2\n")
    elif case == "outside":  # the ship steams north out of a grid that ends at 36.05 deg
        _grid(g, [35.5, 36.05], [126.5, 127.5])
    path = _scenario_file(tmp_path, _row("row4_10kn_turn_360_per_24h"), "bad",
                          {"model": "grid", "file": str(g)}, runs=2, hours=3.0)
    done = cli_in_process("validate", path)
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and expected in lines[0] and "gravity.file" in lines[0], done.stderr


def test_an_anomaly_drives_only_the_vertical_channel_to_its_damped_closed_form(stationary):
    """A constant anomaly Delta_g (stronger gravity) is a vertical accelerometer error
    -Delta_g to an INS on normal gravity.  Damped by the loop of ``strapdown`` (dh' = -dv_D
    - 2 dh / tau, dv_D' = (1 / tau^2 - 2 g / R) dh - Delta_g ... with d_g = -delta_g), the
    height settles at dh = Delta_g tau^2 / (1 - 2 g tau^2 / R) (the INS rises: it
    under-estimates gravity) within 1e-9 after 72 tau.  The closed form leaves out the
    Coriolis coupling of the vertical and east channels (2 Omega cos L both ways, against the
    Schuler loop: a relative effect below (2 Omega cos L / omega_s)^2 = 0.9 %), so the
    covariance's height sigma must match it within that; the Monte-Carlo's height error
    (its sign the closed form's) must match the covariance to 1e-3 (the strapdown's
    discrete loop against the continuous one); held, the anomaly leaves every error at
    zero."""
    from insbench.ins.strapdown import VerticalChannel
    from insbench.timing import Timing
    traj, config = stationary
    gam = earth.gravity(traj.lat0, 0.0)
    R = np.sqrt(np.prod(earth.radii(traj.lat0)))
    tau, dg = 100.0, 25.0 * units.MGAL
    damped = VerticalChannel.named("damped", tau)
    spec = ImuSpec(gravity=gravity.GravityField(constant=gravity.deflection_disturbance(0.0, 0.0, dg, gam)))
    expected = dg * tau**2 / (1.0 - 2.0 * gam * tau**2 / R)
    res = run_mod.covariance_run(traj, spec, config, 2 * 3600.0, step=10.0, vertical=damped)[0]
    cov = np.sqrt(res.P_end[2, 2])
    assert cov == pytest.approx(expected, rel=(2 * OMEGA_IE * np.cos(traj.lat0) / np.sqrt(gam / R)) ** 2)
    held = run_mod.covariance_run(traj, spec, config, 2 * 3600.0, step=10.0, align="none")[0]
    assert held.horizontal_ms.max() == 0.0 and held.P_end[2, 2] == 0.0
    timing = Timing.for_alignment(config, 0.05, 60.0, 2 * 3600.0)
    run = run_mod.align_and_navigate(traj, spec, ImuErrors.fixed(1), [np.random.default_rng(1)],
                                     [np.random.default_rng(2)], config, timing, vertical=damped)
    dh = -run.errors()["down"][0, -1]  # "down" is the height error's negative
    assert dh == pytest.approx(cov, rel=1e-3)
