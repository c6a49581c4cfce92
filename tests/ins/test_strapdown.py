"""Strapdown integrator: conservation with perfect sensors, closed forms of the error model.

Closed forms (derived in docs/error-model.md; stationary, level, heading 0, so
body x, y, z = north, east, down; errors are computed minus true; psi-angle
analysis with the Schuler loop averaged out):

* accelerometer bias b (any horizontal axis, as a complex number N + iE):
  dN + i dE = (b / w_s^2)[1 - exp(i Omega sin(L) t) cos(w_s t)], w_s = sqrt(g/R):
  the offset b/w_s^2 stays, the Schuler oscillation turns at the Foucault rate;
* east gyro bias e_E: dlat = -(e_E / Omega) sin(Omega t) + Schuler ripple;
* north and up gyro bias: dlon grows at (e_N cos L + e_U sin L) rad/s
  (e_U = -bias of the down-pointing z gyro), plus bounded 24 h and Schuler terms.
"""

import numpy as np
import pytest
from scipy import optimize

from conftest import table4_motions, LAT
from insbench import earth, units as u
from insbench.ins import pipeline, strapdown
from insbench.sensors import imu_errors
from insbench.truth import trajectory

DAY = 86400.0


def run(profile, errors=None, dt=0.01, duration=DAY, out_every=None, chunk_s=3600.0, rngs=None,
        **kw):
    errors = errors or imu_errors.ImuErrors.fixed(1)
    out_every = out_every or int(round(60.0 / dt))
    rngs = rngs or [np.random.default_rng(r) for r in range(errors.runs)]
    batch = pipeline.Batch(trajectory.Trajectory(profile), errors, rngs, dt, out_every=out_every, **kw)
    truth, nav = pipeline.simulate(batch, duration, chunk_s=chunk_s)
    return truth, nav, pipeline.nav_errors(truth, nav)


def test_perfect_sensors_stationary_24h_100hz():
    _, _, e = run(trajectory.MotionProfile(lat=LAT))
    assert np.max(e["radial"]) < 0.01
    # attitude round trip: integrating the exact increments reproduces the truth
    assert np.max(np.abs(e["phi"])) < 1e-8


@pytest.mark.parametrize("name", [n for n in table4_motions() if n != "stationary"])
def test_perfect_sensors_table4_motions_24h_100hz(name):
    _, _, e = run(table4_motions()[name])
    assert np.max(e["radial"]) < 0.5, f"{name}: {np.max(e['radial']):.3g} m"
    assert np.max(np.abs(e["v_N"])) < 1e-4 and np.max(np.abs(e["v_E"])) < 1e-4
    if name in ("heading180", "turn90_every_2h"):
        assert np.max(np.abs(e["phi"])) < 1e-8


def test_chunking_is_bit_identical():
    prof = table4_motions()["10kn_sea_state"]
    spec = imu_errors.ImuSpec.from_field_units(gyro_bias_dph=0.01, arw_dpsh=0.003, accel_bias_ug=50,
                                              vrw_ug_rthz=20, gyro_gm_dph=0.002, gyro_gm_tau_s=300,
                                              gyro_sf_ppm=5, accel_misalignment_arcsec=10)

    def go(chunk_s):
        rngs = [np.random.default_rng(s) for s in np.random.SeedSequence(5).spawn(3)]
        return run(prof, imu_errors.draw(spec, rngs), dt=0.01, duration=1200.0, out_every=7,
                   chunk_s=chunk_s, rngs=rngs)[1]

    np.testing.assert_array_equal(go(1200.0), go(13.37))


def _fit(t, y, basis):
    A = np.column_stack(basis)
    c, *_ = np.linalg.lstsq(A, y, rcond=None)
    return c, y - A @ c


def _basis(t, extra):
    """Columns: extra..., constant, and the Foucault-split Schuler pair at w_s +- Omega sin L."""
    ws = earth.schuler_omega(LAT)
    wf = earth.OMEGA_IE * np.sin(LAT)
    cols = list(extra) + [np.ones_like(t)]
    for w in (ws + wf, ws - wf):
        cols += [np.sin(w * t), np.cos(w * t)]
    return cols


@pytest.mark.parametrize("axis", [0, 1])
def test_accelerometer_bias_schuler(axis):
    """dN + i dE = (b / w_s^2) [1 - exp(i Omega sin(L) t) cos(w_s t)] (b as a complex N + iE).

    In NED, -2 omega_ie x dv gives z'' = 2 i Omega sin(L) z' - w_s^2 z + b for z = dN + i dE,
    so the Schuler oscillation turns clockwise seen from above (Foucault); its two
    rotating components have amplitudes (b/w_s^2)(w' -+ wf)/(2 w').  Fit
    c0 + c1 exp(i(wf + w)t) + c2 exp(i(wf - w)t), wf = Omega sin L, with w found
    by variable projection; the Schuler period is 2 pi / w.
    """
    b = np.zeros(3)
    b[axis] = 100 * u.UG
    truth, _, e = run(trajectory.MotionProfile(lat=LAT), imu_errors.ImuErrors.fixed(1, b_a=b), dt=0.1,
                      out_every=100)
    t = truth[:, trajectory.T]
    z = e["north"][0] + 1j * e["east"][0]
    ws = earth.schuler_omega(LAT)
    wf = earth.OMEGA_IE * np.sin(LAT)

    def solve(w):
        A = np.column_stack([np.ones_like(t), np.exp(1j * (wf + w) * t), np.exp(1j * (wf - w) * t)])
        c, *_ = np.linalg.lstsq(A, z, rcond=None)
        return c, np.linalg.norm(z - A @ c)

    w = optimize.minimize_scalar(lambda w: solve(w)[1], bounds=(0.95 * ws, 1.05 * ws),
                                 method="bounded", options={"xatol": 1e-12}).x
    c, res = solve(w)
    bz = b[0] + 1j * b[1]
    assert 2 * np.pi / w == pytest.approx(2 * np.pi / ws, rel=0.005)
    assert c[0] == pytest.approx(bz / ws**2, rel=0.03)
    # exact split of the oscillation for z(0) = z'(0) = 0, w' = sqrt(w_s^2 + wf^2)
    wp = np.hypot(ws, wf)
    assert c[1] == pytest.approx(-bz / ws**2 * (wp - wf) / (2 * wp), rel=0.03)
    assert c[2] == pytest.approx(-bz / ws**2 * (wp + wf) / (2 * wp), rel=0.03)
    # the closed form neglects terms of relative order Omega / w_s = 3.5 % (the 24 h
    # coupling, R_N != R_E): what is left must be of that order at most
    assert res / np.sqrt(len(t)) < 0.03 * abs(bz) / ws**2


def test_east_gyro_bias_24h_latitude_oscillation():
    eps = 0.01 * u.DPH
    truth, _, e = run(trajectory.MotionProfile(lat=LAT), imu_errors.ImuErrors.fixed(1, b_g=[0, eps, 0]),
                      dt=0.1, out_every=600)
    t = truth[:, trajectory.T]
    W = earth.OMEGA_IE
    c, res = _fit(t, e["dlat"][0], _basis(t, [np.sin(W * t), 1 - np.cos(W * t)]))
    assert c[0] == pytest.approx(-eps / W, rel=0.03)
    assert np.std(res) < 0.01 * eps / W  # the model explains the error


@pytest.mark.parametrize("axis", [0, 2])
def test_north_and_up_gyro_bias_longitude_drift(axis):
    eps = 0.01 * u.DPH
    b = np.zeros(3)
    b[axis] = eps
    truth, _, e = run(trajectory.MotionProfile(lat=LAT), imu_errors.ImuErrors.fixed(1, b_g=b),
                      dt=0.1, out_every=600)
    t = truth[:, trajectory.T]
    W = earth.OMEGA_IE
    c, res = _fit(t, e["dlon"][0], _basis(t, [t, np.sin(W * t), 1 - np.cos(W * t)]))
    e_N, e_U = (eps, 0.0) if axis == 0 else (0.0, -eps)  # z gyro points down
    expected = e_N * np.cos(LAT) + e_U * np.sin(LAT)
    assert c[0] == pytest.approx(expected, rel=0.02)
    assert np.std(res) < 0.01 * abs(expected) * DAY


def test_shared_generator_is_refused():
    g = np.random.default_rng(1)
    with pytest.raises(ValueError, match="own Generator"):
        pipeline.Batch(trajectory.Trajectory(trajectory.MotionProfile(lat=LAT)), imu_errors.ImuErrors.fixed(2), [g, g], 0.1)


def test_vertical_channel_modes():
    prof = trajectory.MotionProfile(lat=LAT)
    errs = imu_errors.ImuErrors.fixed(1, b_a=[0, 0, 10 * u.UG])
    # free: unstable with time constant sqrt(R / 2g); damped and held stay bounded
    _, _, e_f = run(prof, errs, dt=0.1, duration=7200.0, out_every=100,
                    vertical=strapdown.VerticalChannel(strapdown.VERT_FREE))
    _, _, e_d = run(prof, errs, dt=0.1, duration=7200.0, out_every=100,
                    vertical=strapdown.VerticalChannel(strapdown.VERT_DAMPED, 100.0))
    _, _, e_h = run(prof, errs, dt=0.1, duration=7200.0, out_every=100)
    tau = np.sqrt(earth.radii(LAT)[0] / (2 * earth.gravity(LAT, 0.0)))
    growth = np.log(np.abs(e_f["down"][0][-1] / e_f["down"][0][-int(3600 / 10)]))
    assert growth == pytest.approx(3600.0 / tau, rel=0.02)
    # damped loop: a constant vertical accel error b settles (20 time constants) at
    # dh = b / (k2 - 2g/R), k2 = 1/tau^2, the free channel's instability 2g/R subtracted
    k_eff = 1 / 100.0**2 - 2 * earth.gravity(LAT, 0.0) / earth.radii(LAT)[0]
    assert abs(e_d["down"][0][-1]) == pytest.approx(10 * u.UG / k_eff, rel=0.02)
    assert np.max(np.abs(e_h["down"])) == 0.0


def test_correction_interface_removes_errors():
    x = strapdown.initial_state(LAT, 0.1, 0.0, [1.0, 2.0, 0.0], [1.0, 0.0, 0.0, 0.0])
    ref = x.copy()
    from insbench import attitude
    x[strapdown.Q] = attitude.quat_normalize(attitude.quat_mult(attitude.rotvec_to_quat([0, 0, -1e-3]), x[strapdown.Q]))
    x[strapdown.V] += [0.1, -0.2, 0.0]
    x[strapdown.LAT] += 1e-6
    phi = attitude.attitude_error(x[strapdown.Q], ref[strapdown.Q])
    strapdown.correct(x, dphi=phi, dv=[0.1, -0.2, 0.0], dpos=[1e-6, 0.0, 0.0])
    np.testing.assert_allclose(x[strapdown.Q], ref[strapdown.Q], atol=1e-15)
    np.testing.assert_allclose(x[strapdown.V], ref[strapdown.V], atol=1e-15)
    assert x[strapdown.LAT] == pytest.approx(ref[strapdown.LAT], abs=1e-16)
    assert x[strapdown.SIN_LAT] == np.sin(x[strapdown.LAT])


def test_compiled_correction_equals_numpy_correction():
    rng = np.random.default_rng(8)
    x = strapdown.initial_state(0.6, 0.1, 5.0, [1.0, -2.0, 0.1], rng.standard_normal(4))
    dphi, dv, dpos = rng.standard_normal((3, 3)) * [[1e-3], [0.1], [1e-5]]
    a, b = x.copy(), x.copy()
    strapdown.correct(a, dphi, dv, dpos)
    strapdown.correct_state(b, dphi, dv, dpos)
    np.testing.assert_allclose(b, a, rtol=1e-14, atol=1e-15)
