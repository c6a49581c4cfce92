"""The turntable's kinematics (``truth.turntable``) against closed forms, and the covariance
analysis with the IMU on it: the modulation of the gyro biases (issue 17, first part)."""

import math
import re

import numpy as np
import pytest

from insbench import units as u
from insbench.estimation import covariance, errormodel
from insbench.sensors.imu_errors import ImuSpec
from insbench.truth import turntable
from insbench.truth.motions import table4_motions
from insbench.truth.trajectory import Trajectory

DEG = math.pi / 180.0
SCHEDULES = {
    "continuous": turntable.continuous(6 * DEG),
    "alternating": turntable.alternating(6 * DEG),
    "indexed 4": turntable.indexed(turntable.FOUR_POSITION, 300.0, 10 * DEG),
    "dual 16": turntable.indexed(turntable.dual_axis_positions(16), 300.0, 10 * DEG),
}


@pytest.mark.parametrize("name", SCHEDULES)
def test_rotation_and_its_rate_agree(name):
    """C_bi is a rotation, and its derivative is C_bi [omega_bi_i x] (central differences,
    away from the rate changes: error h^2/6 |omega|^3, about 1e-9 here)."""
    s = SCHEDULES[name]
    t = np.linspace(1.0, 3 * s.period, 997)
    d = np.abs(np.mod(t[:, None], s.period) - s.changes()[None, :])
    t = t[np.min(np.minimum(d, s.period - d), axis=1) > 0.02]  # (circular distance)
    C = s.C_bi(t)
    np.testing.assert_allclose(np.einsum("kji,kjl->kil", C, C), np.broadcast_to(np.eye(3), C.shape), atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(C), 1.0, atol=1e-12)
    h = 1e-3
    dC = (s.C_bi(t + h) - s.C_bi(t - h)) / (2 * h)
    w = s.omega_bi_i(t)
    from insbench.attitude import skew
    np.testing.assert_allclose(dC, C @ np.array([skew(x) for x in w]), atol=1e-8)


def _mean_over_a_period(s, n=400_000):
    t = (np.arange(n) + 0.5) * (s.period / n)
    return s.C_bi(t).mean(axis=0)


def test_time_averages_over_one_table_period():
    """What the modulation averages: the mean of C_bi over one period, against closed forms.

    * continuous and alternating through 360 deg: diag(0, 0, 1) (the horizontal axes turn
      a whole turn; the vertical one is not modulated);
    * 4-position indexing with its slews: the dwells cancel (0/180 and 90/270), the slews
      leave int cos(theta) dt = (sin b - sin a) / rate each;
    * dual-axis 8 and 16 positions, dwells only: the sum over a grid of Rz(A) Rx(B) is
      (sum Rz(A)) (sum Rx(B)) = diag(0, 0, 4) diag(k, 0, 0) = 0: every axis modulated.
    The midpoint rule's error at the slews' kinks is O(h^2) (h = period / 4e5): 1e-9 allowed.
    """
    horizontal_zero = np.diag([0.0, 0.0, 1.0])
    for name in ("continuous", "alternating"):
        np.testing.assert_allclose(_mean_over_a_period(SCHEDULES[name]), horizontal_zero, atol=1e-9)
    s = SCHEDULES["indexed 4"]
    p = turntable.FOUR_POSITION
    r = 10 * DEG
    cos_int = sin_int = 0.0
    for a, b in zip(p, p[1:] + p[:1]):
        rate = math.copysign(r, b - a)
        cos_int += (math.sin(b) - math.sin(a)) / rate
        sin_int += (math.cos(a) - math.cos(b)) / rate
    mean = _mean_over_a_period(s)
    np.testing.assert_allclose(mean[0, 0], cos_int / s.period, atol=1e-9)
    np.testing.assert_allclose(mean[1, 0], sin_int / s.period, atol=1e-9)
    assert mean[2, 2] == pytest.approx(1.0)
    for n in (8, 16):
        s = turntable.indexed(turntable.dual_axis_positions(n), 600.0, 1e6)  # slews of ~1e-6 s
        np.testing.assert_allclose(_mean_over_a_period(s), np.zeros((3, 3)), atol=1e-6)


def _gyro_bias_responses(table=None, hours=24.0, sigma_dph=0.001):
    """The horizontal position error [m] (N+1, 2, 3) of a stationary INS at 36 deg N from a
    gyro bias of ``sigma_dph`` on each axis alone (the deterministic linear prediction; a
    constant bias has no process noise), no initial navigation errors."""
    lat = 36.0 * u.DEG
    traj = Trajectory(table4_motions(lat)["stationary"])
    spec = ImuSpec.from_field_units(gyro_bias_dph=sigma_dph)
    layout = errormodel.StateLayout.from_spec(spec)
    x0 = np.zeros((layout.n, 3))
    x0[layout["b_g"], :] = np.eye(3) * sigma_dph * u.DPH
    _, x = covariance.propagate_errors(traj, layout, spec, x0, hours * u.HOUR, 10.0, table=table)
    T = errormodel.position_to_metres(np.full(len(x), lat), np.zeros(len(x)))  # (dlat, dlon, dh) -> m
    return np.einsum("kij,kjc->kic", T, x[:, errormodel.POS, :])[:, :2, :]


def _trms(responses, axes):
    """TRMS [m] of the biases of ``axes`` (independent, each 1 sigma): the root of the mean
    over the epochs after t0 of the summed squared horizontal responses (the covariance's
    sigma_N^2 + sigma_E^2 for a constant bias)."""
    r = responses[1:, :, list(axes)]
    return float(np.sqrt(np.mean(np.sum(r ** 2, axis=(1, 2)))))


def test_single_axis_rotation_modulates_the_horizontal_gyro_biases_only():
    """Continuous rotation about the vertical at 6 deg/s: the 24 h TRMS of the horizontal
    gyro biases drops by more than 10x (issue 17); the vertical gyro's bias stays along the
    rotation axis, so its TRMS is the same (to rounding: the table changes nothing it sees)."""
    still, turned = _gyro_bias_responses(), _gyro_bias_responses(SCHEDULES["continuous"])
    xy, xy_rot = _trms(still, (0, 1)), _trms(turned, (0, 1))
    z, z_rot = _trms(still, (2,)), _trms(turned, (2,))
    assert xy_rot < 0.1 * xy, (xy, xy_rot)
    assert z_rot == pytest.approx(z, rel=1e-9)
    # without the table the three biases give the closed form, eq (51) without its
    # accelerometer term (the covariance and the index agree to 0.3 % at 24 h: 1 % allowed)
    from insbench.analysis import index
    want = index.eq51(0.001 * u.DPH, 0.0, 36.0 * u.DEG, 24 * u.HOUR)
    assert _trms(still, (0, 1, 2)) == pytest.approx(want, rel=1e-2)


def _heading_error(table, hours=1.0, sf_ppm=10.0):
    """phi_D [rad] (N+1,) of a stationary INS at 36 deg N whose vertical gyro alone has a
    scale-factor error of ``sf_ppm``, on the table (deterministic linear prediction)."""
    lat = 36.0 * u.DEG
    traj = Trajectory(table4_motions(lat)["stationary"])
    spec = ImuSpec.from_field_units(gyro_sf_ppm=sf_ppm)
    layout = errormodel.StateLayout.from_spec(spec)
    x0 = np.zeros(layout.n)
    x0[layout["sf_g"].start + 2] = sf_ppm * 1e-6
    t, x = covariance.propagate_errors(traj, layout, spec, x0, hours * u.HOUR, 10.0, table=table)
    return t, x[:, errormodel.PHID]


def test_vertical_gyro_scale_factor_under_one_way_rotation():
    """The classic residual of a one-way rotation: the vertical gyro's scale factor dk reads
    its rate, the table's theta_dot plus the Earth rate's vertical part -Omega sin L (down
    axis), as (1 + dk) times it, so the heading error grows as dk (theta_dot - Omega sin L) t,
    dk x (table angle) for the most part (a closed form).  The Earth rate couples the heading
    error through the tilt back into itself, a relative departure growing as t^2 (1.3 % at
    1 h, measured): over 10 min it is 4e-4, and 1e-3 is allowed.  An alternating rotation
    through 360 deg undoes the table's part every period: at each whole period the heading
    error is the still IMU's, and it never exceeds dk x 360 deg beyond it."""
    from insbench.earth import OMEGA_IE
    dk, rate, lat = 10e-6, 6 * DEG, 36.0 * u.DEG
    t, phi = _heading_error(turntable.continuous(rate), hours=1 / 6, sf_ppm=10.0)
    np.testing.assert_allclose(np.abs(phi[1:]), dk * (rate - OMEGA_IE * math.sin(lat)) * t[1:], rtol=1e-3)
    _, still = _heading_error(None, hours=1 / 6, sf_ppm=10.0)
    s = turntable.alternating(rate)
    t, phi = _heading_error(s, hours=1 / 6, sf_ppm=10.0)
    assert np.max(np.abs(phi - still)) <= dk * 2 * math.pi * (1 + 1e-3)
    whole = np.isclose(np.mod(t, s.period), 0.0) & (t > 0)
    assert whole.any() and np.all(np.abs(phi[whole] - still[whole]) < 1e-3 * dk * 2 * math.pi)


# ------------------------------------------------------------------ scenarios on a turntable

ROOT = __import__("pathlib").Path(__file__).resolve().parents[2]


def _gyro_part(doc, axis):
    return sum(s["trms2_nmi2"] for s in doc["sources"] if s["name"] == f"gyro_bias_dph {axis}")


@pytest.fixture(scope="module")
def row1_budgets():
    """The error budgets (``studies.budget.document``) of scenarios/rotation/row1_continuous.yaml
    (Table 4 row 1, 6 deg/s about the vertical from the fine alignment on) with its table and
    without it: (on, off)."""
    from insbench import scenario
    from insbench.studies import budget
    sc = scenario.load(ROOT / "scenarios/rotation/row1_continuous.yaml")
    still = sc.model_copy(update={"turntable": None})
    return (budget.document(sc, budget.scenario_budget(sc)),
            budget.document(still, budget.scenario_budget(still)))


def test_a_rotation_scenario_cuts_the_horizontal_gyro_biases_by_its_budget(row1_budgets):
    """Row 1 on its continuous table against itself without the table, by the error budget:
    the horizontal gyro biases' part of the 24 h TRMS^2 drops by more than 10^2 (the issue
    asks 10x of the TRMS, i.e. 100x of TRMS^2); the vertical gyro bias's part stays within
    1 % (measured 3e-4: the fine filter's estimates of the other biases move its coupling
    through the tilt a little)."""
    on, off = row1_budgets
    horizontal = [_gyro_part(d, "x") + _gyro_part(d, "y") for d in (off, on)]
    assert horizontal[1] < 1e-2 * horizontal[0], horizontal
    assert _gyro_part(on, "z") == pytest.approx(_gyro_part(off, "z"), rel=1e-2)
    assert on["total_trms_nmi"] < off["total_trms_nmi"]


def test_the_angle_random_walk_is_the_same_on_a_turning_table(row1_budgets):
    """White gyro noise of equal PSD on the three axes is isotropic: resolved through any
    rotation, its PSD in n is the same N^2 I, so the angle random walk's part of the TRMS^2
    (the sum over the three axes' sources) cannot depend on the table.  Within 0.5 %
    (measured 9e-5, what the fine alignment's different estimates on the turning table leave);
    the mean attitude of each step in place of the step mean of C q C^T had it 4.8 % low."""
    on, off = row1_budgets
    arw = [sum(x["trms2_nmi2"] for x in d["sources"] if x["name"].startswith("arw_dpsh "))
           for d in (on, off)]
    assert arw[0] > 0 and arw[0] == pytest.approx(arw[1], rel=5e-3), arw


def test_the_process_noise_of_a_turning_step_is_the_step_mean_of_its_rotated_psd():
    """The PSD of a white noise on the IMU's axes, over a step in which the table turns
    through a = w T about the down axis, against its closed form: with R(theta) the turn,
    mean R diag(q_x, q_y) R^T = (q_x + q_y)/2 I + (q_x - q_y)/2 (sin a / a)
    [[cos 2m, sin 2m], [sin 2m, -cos 2m]] (m the mid-step angle), the down axis' q_z
    unchanged; then resolved through the ship's constant attitude.  Unequal noises on the
    axes so that every term is seen.  The stream samples every 0.1 s at the midpoints, a
    midpoint rule on cos 2 theta with relative error (2 w h)^2 / 24 = 2e-5 at 6 deg/s, so
    1e-4 of q; the mean attitude's C_bar q C_bar^T would be off by 1 - (sin(a/2)/(a/2))^2,
    9 % at a = 60 deg and all of it at a = 360 deg.  (A free vertical channel: held, the
    model zeroes the vertical velocity's noise.)"""
    from insbench.ins import strapdown
    w = 6 * DEG
    traj = Trajectory(table4_motions(36 * DEG)["stationary"])
    spec = ImuSpec.from_field_units(arw_dpsh=[0.001, 0.004, 0.002], vrw_ug_rthz=[30.0, 5.0, 10.0])
    layout = errormodel.StateLayout.from_spec(spec)
    C_bn = traj.C_bn0
    for T, t0 in ((10.0, 0.0), (30.0, 120.0), (60.0, 40.0)):
        stream = errormodel.KinematicsStream(traj, T, t0, 0.1, turntable.continuous(w))
        kin = stream.next(3)
        Q = errormodel.process_noise(layout, kin, spec, strapdown.VerticalChannel(strapdown.VERT_FREE))
        a = w * T
        for k in range(3):
            m = w * (t0 + T * (k + 0.5))
            for rows, noise in ((errormodel.ATT, spec.gyro.noise), (errormodel.VEL, spec.accel.noise)):
                qx, qy, qz = noise ** 2
                c, s, f = math.cos(2 * m), math.sin(2 * m), math.sin(a) / a
                M = np.array([[(qx + qy) / 2 + (qx - qy) / 2 * f * c, (qx - qy) / 2 * f * s, 0.0],
                              [(qx - qy) / 2 * f * s, (qx + qy) / 2 - (qx - qy) / 2 * f * c, 0.0],
                              [0.0, 0.0, qz]])
                np.testing.assert_allclose(Q[k, rows, rows], C_bn @ M @ C_bn.T, rtol=0,
                                           atol=1e-4 * noise.max() ** 2)


def test_the_rotation_example_does_not_move_with_the_covariance_step():
    """A converged discretisation: row 1 on its continuous table (a 60 deg turn per 10 s
    step) gives the same 24 h TRMS at covariance steps of 2, 10 and 30 s within 0.1 % and
    the 1 s reference within 0.05 % (measured 1e-4 between 2 and 30 s: the 0.1 s
    sub-samples' quadrature of the table's turn; the mean attitude's PSD gave 0.6725, 0.7170
    and 0.7241 nmi, 7 % apart)."""
    from insbench import scenario
    from insbench.studies import study
    sc = scenario.load(ROOT / "scenarios/rotation/row1_continuous.yaml")
    trms = {}
    for step in (1.0, 2.0, 10.0, 30.0):
        analysis = sc.analysis.model_copy(update={"covariance_step_s": step})
        trms[step] = study.covariance_trms(sc.model_copy(update={"analysis": analysis}))[0]
    assert max(trms.values()) - min(trms.values()) < 1e-3 * trms[10.0], trms
    for step in (2.0, 10.0, 30.0):
        assert trms[step] == pytest.approx(trms[1.0], rel=5e-4), trms


def test_a_gyro_scale_factor_alone_on_a_continuous_table_runs():
    """A covariance rank-deficient by construction (one error source, 0.01 ppm of gyro
    scale factor: most states exactly known) is not refused for round-off (it was, at
    t = 54000 s), and the one-way rotation reads the table through the vertical gyro's
    scale factor: the heading error at the start of navigation is dk times the angle the
    table turned during the fine alignment, within 2 % (measured 1.1 % less: the
    gyrocompassing of the fine filter sees part of it)."""
    from insbench import scenario
    from insbench.studies import study
    sc = scenario.loads(
        "extends: rotation/row1_continuous.yaml\nname: sf_only\n"
        "errors: {set: all, preset: null, section4: {gyro_bias_dph: 0, arw_dpsh: 0, accel_bias_ug: 0},\n"
        "  additional: {gyro_sf_ppm: 0.01, gyro_misalignment_arcsec: 0, accel_sf_ppm: 0,\n"
        "               accel_misalignment_arcsec: 0}}\n", ROOT / "scenarios/sf_only.yaml")
    trms, cres, _ = study.covariance_trms(sc)
    assert cres.layout.names[errormodel.N_NAV:] == ["sf_g_x", "sf_g_y", "sf_g_z"]
    assert np.isfinite(trms) and trms > 0
    table = sc.table_schedule()
    turned = np.diff(table.angles(np.array([sc.alignment.coarse_s, cres.t[0]]))[0][:, 0])[0]
    assert turned == pytest.approx(6 * DEG * (3600.0 - sc.alignment.coarse_s), rel=1e-3)
    assert math.sqrt(cres.var_phi[0, 2]) == pytest.approx(0.01e-6 * turned, rel=2e-2)


@pytest.mark.parametrize("section, says", [
    ("{scheme: indexed}", "give positions or positions_deg"),
    ("{scheme: continuous}", "needs rate_dps"),
    ("{scheme: alternating, rate_dps: -6}", "is a magnitude"),
    ("{scheme: indexed, positions_deg: [0, [90, 0]]}", "all angles (single axis) or all pairs"),
    ("{scheme: continuous, rate_dps: 59}\nmotion: {heading_segments: [{type: turn_by, angle_deg: 90, rate_dps: 13}]}",
     "turns at up to 72 deg/s (ship and table)"),
    ("{scheme: continuous, rate_dps: 6}\naiding: {gnss: {}}", "turntable with aiding"),
    # absurd but finite (issue 37): a swing of 1e-9 deg ran for hours, stops of 1e300 deg ran
    ("{scheme: alternating, rate_dps: 10, angle_deg: 1.0e-9}",
     "changes its motion every 8.36e-06 s on average (at least 0.1 s"),
    ("{scheme: indexed, positions_deg: [0, 1.0e-9], dwell_s: 0}", "at least 0.1 s: longer legs or dwells"),
    ("{scheme: indexed, positions_deg: [0, 1.0e300]}", "positions_deg.1: 1e+300 deg is not a stop within one turn"),
    ("{scheme: indexed, positions_deg: [[0, 0], [90, -400]]}", "positions_deg.1: -400 deg is not a stop"),
])
def test_bad_turntable_sections_are_one_line(section, says):
    from insbench import scenario
    text = ("name: x\nsite: {lat_deg: 36.0}\nerrors: {preset: paper_section4}\nimu: {rate_hz: 100}\n"
            f"turntable: {section}\n")
    with pytest.raises(scenario.ScenarioError, match=re.escape(says)) as e:
        scenario.loads(text, "t.yaml")
    assert "\n" not in str(e.value) and str(e.value).startswith("t.yaml: ")


# ------------------------------------------------------------------ the truth on a table

def _sea_state_traj(sea=True):
    """The sea-state example's ship (10 kn on 040 deg, roll 5 deg / 10 s, pitch 2 deg / 7 s,
    heave 1 m / 8 s; ``sea=False``: stationary and level), started at 36 deg N."""
    from insbench.truth import trajectory as tr
    motion = tr.SeaState(roll=(tr.Sinusoid(5 * DEG, 10.0),), pitch=(tr.Sinusoid(2 * DEG, 7.0, 17 * DEG),),
                         heave=(tr.Sinusoid(1.0, 8.0),))
    if not sea:
        return Trajectory(tr.MotionProfile(lat=36 * DEG, heading=40 * DEG))
    return Trajectory(tr.MotionProfile(lat=36 * DEG, heading=40 * DEG, speed=10 * u.KNOT, sea=motion))


#: the scenarios' schedules: ramps at 10 deg/s^2, started after a 300 s coarse window
RAMPED = {
    "continuous": turntable.continuous(6 * DEG, 10 * DEG).starting_at(300.0),
    "alternating": turntable.alternating(6 * DEG, 2 * math.pi, 10 * DEG).starting_at(300.0),
    "indexed 4": turntable.indexed(turntable.FOUR_POSITION, 300.0, 10 * DEG, 10 * DEG).starting_at(300.0),
    "dual 16": turntable.indexed(turntable.dual_axis_positions(16), 300.0, 10 * DEG,
                                 10 * DEG).starting_at(300.0),
}


@pytest.mark.parametrize("sea, name, rate_hz", [
    (False, "continuous", 100), (False, "alternating", 100), (False, "indexed 4", 100),
    (False, "dual 16", 100), (True, "alternating", 100), (True, "indexed 4", 100),
    (True, "dual 16", 100), (True, "continuous", 100)])
def test_perfect_sensors_on_a_turning_table_stay_within_a_millimetre_in_24_h(sea, name, rate_hz):
    """Conservation: the exact increments of the IMU on the table, integrated by the
    strapdown from the true state, stay within 1e-3 m horizontally over 24 h (issue 17), and
    the strapdown's attitude is the IMU's, C_bn C_bi, to 1e-9 rad (so the truth's table stage
    and the schedule's kinematics agree).  Ship at rest or in the sea state at 10 kn, IMU at
    100 Hz.  Each of the strapdown's refinements is needed by one case here (measured, each
    taken out alone): the exact rotation compensation (dual axis: the inner axis turns g
    across the IMU), the cubic-exact coning and sculling (the indexed slews in the seaway),
    the third-order coning term (continuous rotation in the seaway), the compensated sums
    (the dwells at rest), and the ramped rates of the schedules (rate steps: 2 m)."""
    from insbench.studies import drift
    d = drift.trajectory_drift(_sea_state_traj(sea), 36.0, 24.0, rate_hz, 60.0, RAMPED[name])
    assert d["max_horizontal_error_m"] <= 1e-3, d
    assert d["max_attitude_error_rad"] <= 1e-9, d


def test_the_increments_on_a_turning_table_against_a_closed_form():
    """A level ship at rest, the table turning at a constant rate W about the down axis: the
    IMU senses omega_i = Rz(-W t) omega_ib_b + W e_z, whose integral over a sample is closed
    form, (sin and cos differences)/W for the horizontal axes and (omega_z + W) dt for the
    vertical one; f_i = Rz(-W t) f_b likewise.  The truth's increments agree to 1e-15 rad
    (1e-13 m/s), two-point Gauss-Legendre per sample being far below that (h^5 W^4 / 4320)."""
    from insbench.truth.ideal_imu import TruthStream
    traj = _sea_state_traj(sea=False)
    W, dt, n = 6 * DEG, 0.01, 2000
    table = turntable.continuous(W)  # a rate step at t = 0: constant rate from the first sample
    dth, dv, _ = TruthStream(traj, dt, table=table).next(n)
    dth_b, dv_b, _ = TruthStream(traj, dt).next(n)
    w_b, f_b = dth_b[0] / dt, dv_b[0] / dt  # constant at rest
    t0, t1 = np.arange(n) * dt, (np.arange(n) + 1) * dt
    ci = (np.sin(W * t1) - np.sin(W * t0)) / W  # int cos(W t) dt
    si = (np.cos(W * t0) - np.cos(W * t1)) / W  # int sin(W t) dt

    def turned(v):  # int Rz(-W t) v dt
        return np.column_stack([ci * v[0] + si * v[1], -si * v[0] + ci * v[1], np.full(n, dt * v[2])])
    np.testing.assert_allclose(dth, turned(w_b) + np.array([0.0, 0.0, W * dt]), rtol=0, atol=1e-15)
    np.testing.assert_allclose(dv, turned(f_b), rtol=0, atol=1e-13)


def test_the_increments_through_a_table_ramp_against_adaptive_quadrature():
    """The spin-up ramp of a continuous rotation (6 deg/s reached at 10 deg/s^2 peak, T = 0.94
    s) on a level ship at rest: each sample's increments against scipy's adaptive quadrature
    of omega_i = Rz(-A) omega_ib_b + A_dot e_z and f_i = Rz(-A) f_b, A and A_dot from the
    schedule: to 1e-16 rad and 1e-14 m/s (``trajectory.RAMP_SPLIT`` pieces per sample: the
    quadrature's bound is 4e-17 rad here; a whole sample per piece would err by 1.5e-13)."""
    import scipy.integrate
    from insbench.truth.ideal_imu import TruthStream
    traj = _sea_state_traj(sea=False)
    table = turntable.continuous(6 * DEG, 10 * DEG).starting_at(0.5)
    dt, n = 0.01, 160  # from before the ramp to past its end (0.5 + 0.94 s)
    dth, dv, _ = TruthStream(traj, dt, table=table).next(n)
    dth_b, dv_b, _ = TruthStream(traj, dt).next(1)
    w_b, f_b = dth_b[0] / dt, dv_b[0] / dt

    def imu(t, v, rate):
        (A, _), (A_dot, _) = table.angles(np.array([t]))[0][0], table.angles(np.array([t]))[1][0]
        c, s_ = math.cos(A), math.sin(A)
        return np.array([c * v[0] + s_ * v[1], -s_ * v[0] + c * v[1], v[2] + (A_dot if rate else 0.0)])
    for k in range(n):
        t0, t1 = k * dt, (k + 1) * dt
        want_t = scipy.integrate.quad_vec(lambda t: imu(t, w_b, True), t0, t1, epsabs=1e-19, epsrel=1e-14)[0]
        want_v = scipy.integrate.quad_vec(lambda t: imu(t, f_b, False), t0, t1, epsabs=1e-17, epsrel=1e-14)[0]
        np.testing.assert_allclose(dth[k], want_t, rtol=0, atol=1e-16)
        np.testing.assert_allclose(dv[k], want_v, rtol=0, atol=1e-14)


def test_monte_carlo_of_the_gyro_biases_on_the_table_against_the_covariance():
    """The nonlinear runs (truth on the table, strapdown) with a gyro bias on one axis each,
    against the linear prediction of the covariance analysis on the same table: the 24 h
    TRMS of each agree within 1e-3 (the linear error model against the full integration,
    two independent codes; what is left is nonlinear, of the order of the error over the
    Earth's radius, 1000 m / 6.4e6 m = 1.6e-4: measured 1.4e-4 at most); and the Monte-Carlo shows the
    modulation itself: the horizontal biases' TRMS cut by more than 10x, the vertical one's
    unchanged (1 %)."""
    from insbench.ins import pipeline
    from insbench.sensors import imu_errors
    lat = 36.0 * u.DEG
    traj = Trajectory(table4_motions(lat)["stationary"])
    table = turntable.continuous(6 * DEG, 10 * DEG)
    b = 0.001 * u.DPH
    trms = {}
    for name, tab in (("still", None), ("turned", table)):
        errors = imu_errors.ImuErrors.fixed(3, b_g=np.eye(3) * b)
        batch = pipeline.Batch(traj, errors, [np.random.default_rng(k) for k in range(3)], 0.01,
                               out_every=1000, table=tab)
        truth, nav = pipeline.simulate(batch, 24 * u.HOUR, workers=2)
        e = pipeline.nav_errors(truth, nav, tab)
        trms[name] = np.sqrt(np.mean(e["north"][:, 1:] ** 2 + e["east"][:, 1:] ** 2, axis=1))
        # the linear prediction on a 10 s grid; the runs on a 10 s grid too
        pred = _gyro_bias_responses(tab)
        np.testing.assert_allclose(trms[name], np.sqrt(np.mean(np.sum(pred[1:] ** 2, axis=1), axis=0)),
                                   rtol=1e-3)
    assert np.all(trms["turned"][:2] < 0.1 * trms["still"][:2]), trms
    assert trms["turned"][2] == pytest.approx(trms["still"][2], rel=1e-2)


def test_a_rotation_scenario_runs_its_monte_carlo_and_agrees_with_its_covariance(tmp_path):
    """scenarios/rotation/row1_dual_16pos.yaml end to end through ``insbench run``: the fine
    alignment on the turning table, 24 h on the dual-axis sequence, 40 runs.  The runs' mean
    TRMS^2 against the covariance's TRMS^2: within 3.5 standard errors of the mean (the
    standard error from the runs' own spread; seed fixed)."""
    import json
    import pandas as pd
    from insbench import cli
    out = tmp_path / "o"
    assert cli.main(["run", str(ROOT / "scenarios/rotation/row1_dual_16pos.yaml"), "--runs", "40",
                     "--out", str(out), "--quiet", "--workers", "1"]) in (0, None)
    cov = json.loads((out / "summary.json").read_text())["trms_nmi"]["covariance"]
    sq = pd.read_parquet(out / "runs.parquet")["trms_nmi"].to_numpy() ** 2
    assert len(sq) == 40
    assert abs(sq.mean() - cov ** 2) < 3.5 * sq.std(ddof=1) / np.sqrt(len(sq)), (sq.mean(), cov ** 2)


def _encoder_scenario(tmp_path, attitude="ship", runs=40):
    path = tmp_path / f"enc_{attitude}.yaml"
    path.write_text(
        f"extends: {ROOT / 'scenarios/rotation/row1_indexed_4pos.yaml'}\nname: enc\n"
        "turntable: {scheme: indexed, positions: 4pos, dwell_s: 300, slew_rate_dps: 10, "
        f"encoder_bias_arcsec: 30, encoder_noise_arcsec: 10, attitude: {attitude}}}\n"
        f"navigation: {{duration_h: 2}}\nanalysis: {{runs: {runs}}}\n")
    from insbench import scenario
    return scenario.load(path)


def test_the_ship_attitude_through_the_encoders_is_the_imu_attitude_plus_the_readout(tmp_path):
    """The same runs reported both ways (``attitude: ship`` and ``imu``): per run and epoch the
    difference of the attitude errors is the readout's, ``turntable.phi_readout(C_bn, A, dA,
    dB)`` with the encoders' errors read again from the runs' streams: to 1e-8 rad, the
    neglected second-order terms being (30 arcsec)^2 = 2e-8 rad^2 / rad."""
    from insbench.attitude import euler_to_dcm
    from insbench.runs import worker
    from insbench.truth import trajectory as tr
    ship, imu = (_encoder_scenario(tmp_path, a, runs=3) for a in ("ship", "imu"))
    ids = [0, 1, 2]
    a, b = (worker.run_batch(sc.model_dump_json(), ids) for sc in (ship, imu))
    timing = ship.timing()
    every = timing.decimate
    t_all = ship.alignment.duration_h * u.HOUR + timing.dt * timing.out_every * np.arange(
        (len(a["t"]) - 1) * every + 1)  # every record's time: the encoders read at each
    read = worker.encoder_readings(ship, t_all, ids)[:, ::every]
    t = t_all[::every]
    np.testing.assert_allclose(t - t[0], a["t"] - a["t"][0], atol=1e-9)
    true = ship.table_schedule().angles(t)[0]
    rec = ship.trajectory().at(t)
    C_bn = euler_to_dcm(rec[:, tr.YAW], rec[:, tr.PITCH], rec[:, tr.ROLL])
    for k in range(len(ids)):
        got = np.stack([a[f"phi_{c}"][k] - b[f"phi_{c}"][k] for c in "NED"], axis=-1)
        d = read[k] - true
        assert np.all(d[:, 1] == 0.0)  # a single-axis table: no inner encoder
        want = turntable.phi_readout(C_bn, true[:, 0], d[:, 0], d[:, 1])
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-8)
        assert np.std(want[:, 2]) > 0.3 * ship.turntable.readout().noise_sigma  # the noise is in


def test_the_encoders_heading_error_in_monte_carlo_and_covariance(tmp_path):
    """40 runs of 2 h with 30 arcsec encoder biases and 10 arcsec noise, the ship's heading
    reported: the runs' mean square heading error at the end against the covariance's
    variance (the IMU's plus the readout's, ``turntable.ship_attitude_variance``): the ratio
    within the chi-square bounds of 40 degrees of freedom at 0.1 % on each side.  The
    readout is most of it (its 31.6 arcsec against the IMU's own heading sigma)."""
    import pandas as pd
    import scipy.stats
    from insbench import cli
    _encoder_scenario(tmp_path)
    out = tmp_path / "o"
    assert cli.main(["run", str(tmp_path / "enc_ship.yaml"), "--out", str(out), "--quiet",
                     "--workers", "1"]) in (0, None)
    env = pd.read_parquet(out / "envelopes.parquet")
    cov = pd.read_parquet(out / "covariance.parquet")
    ms = env[env.series == "phi_D"].rms.iloc[-1] ** 2
    var = cov["sigma_phi_D_rad"].iloc[-1] ** 2
    lo, hi = scipy.stats.chi2.ppf([1e-3, 1 - 1e-3], 40) / 40
    assert lo < ms / var < hi, (ms / var, lo, hi)
    assert var > (30 * u.ARCSEC) ** 2


def test_the_closed_form_index_is_not_offered_for_a_turntable():
    """The paper's index (eqs 48 and 58) takes the sensor errors fixed in a level, still IMU:
    a rotation scenario has none (its report and recording show covariance and Monte-Carlo
    only), the same scenario without its table has it."""
    from insbench import scenario
    from insbench.studies import study
    sc = scenario.load(ROOT / "scenarios/rotation/row1_continuous.yaml")
    assert study.index_trms(sc) is None
    assert study.index_trms(sc.model_copy(update={"turntable": None})) > 0.0
