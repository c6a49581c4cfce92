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
    d = np.abs(np.mod(t[:, None], s.period) - s.t0[None, :])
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

ROOT = __import__("pathlib").Path(__file__).resolve().parent.parent


def _gyro_part(doc, axis):
    return sum(s["trms2_nmi2"] for s in doc["sources"] if s["name"] == f"gyro_bias_dph {axis}")


def test_a_rotation_scenario_cuts_the_horizontal_gyro_biases_by_its_budget():
    """scenarios/rotation/row1_continuous.yaml (Table 4 row 1, 6 deg/s about the vertical
    from the fine alignment on) against itself without the table, by the error budget: the
    horizontal gyro biases' part of the 24 h TRMS^2 drops by more than 10^2 (the issue asks
    10x of the TRMS, i.e. 100x of TRMS^2); the vertical gyro bias's part stays within 1 %
    (measured 3e-4: the fine filter's estimates of the other biases move its coupling
    through the tilt a little)."""
    from insbench import scenario
    from insbench.runs import budget
    sc = scenario.load(ROOT / "scenarios/rotation/row1_continuous.yaml")
    on = budget.document(sc, budget.scenario_budget(sc))
    off = budget.document(sc.model_copy(update={"turntable": None}),
                          budget.scenario_budget(sc.model_copy(update={"turntable": None})))
    horizontal = [_gyro_part(d, "x") + _gyro_part(d, "y") for d in (off, on)]
    assert horizontal[1] < 1e-2 * horizontal[0], horizontal
    assert _gyro_part(on, "z") == pytest.approx(_gyro_part(off, "z"), rel=1e-2)
    assert on["total_trms_nmi"] < off["total_trms_nmi"]


@pytest.mark.parametrize("section, says", [
    ("{scheme: indexed}", "give positions or positions_deg"),
    ("{scheme: continuous}", "needs rate_dps"),
    ("{scheme: alternating, rate_dps: -6}", "is a magnitude"),
    ("{scheme: indexed, positions_deg: [0, [90, 0]]}", "all angles (single axis) or all pairs"),
    ("{scheme: continuous, rate_dps: 59}\nmotion: {heading_segments: [{type: turn_by, angle_deg: 90, rate_dps: 13}]}",
     "turns at up to 72 deg/s (ship and table)"),
    ("{scheme: continuous, rate_dps: 6}\naiding: {gnss: {}}", "turntable with aiding"),
])
def test_bad_turntable_sections_are_one_line(section, says):
    from insbench import scenario
    text = ("name: x\nsite: {lat_deg: 36.0}\nerrors: {preset: paper_section4}\nimu: {rate_hz: 100}\n"
            f"turntable: {section}\n")
    with pytest.raises(scenario.ScenarioError, match=re.escape(says)) as e:
        scenario.loads(text, "t.yaml")
    assert "\n" not in str(e.value) and str(e.value).startswith("t.yaml: ")


def test_the_monte_carlo_on_a_turntable_is_refused_before_anything_is_written(tmp_path, capsys):
    from insbench import cli
    path = ROOT / "scenarios/rotation/row1_indexed_4pos.yaml"
    out = tmp_path / "o"
    with pytest.raises(SystemExit) as e:
        cli.main(["run", str(path), "--out", str(out), "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert e.value.code == 2 and len(err) == 1 and "turntable" in err[0] and "--no-mc" in err[0], err
    assert not out.exists()
