"""IMU error model: statistics of the simulated errors against their specification.

Every bound is a two-sided chi-square (or normal) interval at probability
1 - 1e-4 per check, so with the ~60 checks below a correct model fails with
probability < 1 % for an arbitrary seed; the seeds are fixed.
"""

import numpy as np
import pytest
from scipy import stats

from insbench import units as u
from insbench.sensors import imu_errors

P = 1e-4
DT = 0.01


def chi2_bounds(dof):
    return stats.chi2.ppf(P / 2, dof) / dof, stats.chi2.ppf(1 - P / 2, dof) / dof


def noise_only(spec, n, seed=1):
    rng = np.random.default_rng(seed)
    err = imu_errors.ImuErrors.fixed(1, spec=spec)
    z = np.zeros((n, 3))
    return imu_errors.corrupt(z, z, DT, err, 0, rng)[:2]


SPEC = imu_errors.ImuSpec.from_field_units(arw_dpsh=0.0011, vrw_ug_rthz=30.0)
N_ARW = 0.0011 * u.DPSH
N_VRW = 30.0 * u.UG_PER_RTHZ


def test_field_units_convert_once():
    assert SPEC.gyro.noise == pytest.approx(0.0011 * np.pi / 180 / 60)
    assert SPEC.accel.noise == pytest.approx(30e-6 * 9.80665)


@pytest.mark.parametrize("sensor, N", [(0, N_ARW), (1, N_VRW)])
def test_random_walk_increment_variance(sensor, N):
    n = 2**18
    x = noise_only(SPEC, n)[sensor]
    lo, hi = chi2_bounds(n)  # mean known to be zero: sum x^2 / sigma^2 ~ chi2(n)
    for i in range(3):
        ratio = np.mean(x[:, i] ** 2) / (N**2 * DT)
        assert lo < ratio < hi


@pytest.mark.parametrize("sensor, N", [(0, N_ARW), (1, N_VRW)])
def test_random_walk_spectral_density_is_flat_at_N2(sensor, N):
    """Averaged periodogram of the rate noise x/dt: two-sided PSD N^2 in every band."""
    L, K = 1024, 128
    x = noise_only(SPEC, L * K, seed=2)[sensor] / DT
    X = np.fft.rfft(x.reshape(K, L, 3), axis=1)
    psd = (np.abs(X) ** 2 * DT / L).mean(axis=0)[1:-1]  # drop DC and Nyquist: chi2(2)/2 each
    bands = np.array_split(np.arange(psd.shape[0]), 8)
    for idx in bands:
        lo, hi = chi2_bounds(2 * K * len(idx))
        for i in range(3):
            assert lo < psd[idx, i].mean() / N**2 < hi


def test_gauss_markov_variance_and_correlation_time():
    """Across R independent runs: Var m(t) = sigma^2, corr(m(t), m(t + tau)) = 1/e."""
    sigma, tau, R = 0.003 * u.DPH, 50.0, 4000
    spec = imu_errors.ImuSpec(gyro=imu_errors.SensorSpec(gm_sigma=sigma, gm_tau=tau))
    rngs = [np.random.default_rng(s) for s in np.random.SeedSequence(3).spawn(R)]
    err = imu_errors.draw(spec, rngs)
    z = np.zeros((int(tau / DT), 3))
    m0, m1, inc = np.empty((R, 3)), np.empty((R, 3)), np.empty((R, 3))
    for r in range(R):
        st = imu_errors.initial_state(err, r)
        imu_errors.corrupt(z[:1000], z[:1000], DT, err, r, rngs[r], st)  # 10 s in
        m0[r] = st[:3]
        out, _, _ = imu_errors.corrupt(z, z, DT, err, r, rngs[r], st)
        m1[r] = st[:3]
        inc[r] = out.sum(axis=0)
    lo, hi = chi2_bounds(R)
    zq = stats.norm.ppf(1 - P / 2)
    for i in range(3):
        assert lo < np.mean(m0[:, i] ** 2) / sigma**2 < hi
        rho = np.corrcoef(m0[:, i], m1[:, i])[0, 1]
        assert abs(np.arctanh(rho) - np.arctanh(np.exp(-1))) < zq / np.sqrt(R - 3)  # Fisher z
    # the increments integrate the process: E[int m dt | m0] = m0 tau (1 - e^-1)
    slope = np.sum(inc * m0) / np.sum(m0 * m0)
    assert slope == pytest.approx(tau * (1 - np.exp(-1)), rel=0.05)


def test_random_constants_are_drawn_with_their_sigmas():
    spec = imu_errors.ImuSpec.from_field_units(gyro_bias_dph=0.0011, accel_bias_ug=30, gyro_sf_ppm=5,
                                       gyro_misalignment_arcsec=3, accel_sf_ppm=40,
                                       accel_misalignment_arcsec=20)
    R = 3000
    err = imu_errors.draw(spec, [np.random.default_rng(s) for s in np.random.SeedSequence(4).spawn(R)])
    lo, hi = chi2_bounds(3 * R)
    checks = [(err.b_g, 0.0011 * u.DPH), (err.b_a, 30 * u.UG),
              (np.diagonal(err.K_g, axis1=1, axis2=2) - 1, 5e-6),
              (np.diagonal(err.K_a, axis1=1, axis2=2) - 1, 40e-6),
              (err.K_g[:, [0, 1, 2], [1, 2, 0]], 3 * u.ARCSEC),
              (err.K_a[:, [1, 2, 0], [0, 1, 2]], 20 * u.ARCSEC)]
    for x, s in checks:
        assert lo < np.mean(x**2) / s**2 < hi


def test_bias_scale_factor_misalignment_act_on_increments():
    K = np.eye(3) + np.array([[10e-6, 2e-6, 0], [0, -5e-6, 0], [1e-6, 0, 0]])
    err = imu_errors.ImuErrors.fixed(1, b_g=[1e-7, 0, -2e-7], K_g=K)
    dth = np.random.default_rng(0).normal(size=(100, 3)) * 1e-3
    out, _, _ = imu_errors.corrupt(dth, dth, DT, err, 0, np.random.default_rng(0))
    np.testing.assert_allclose(out, dth @ K.T + np.array([1e-7, 0, -2e-7]) * DT, rtol=0, atol=1e-19)


def test_quantisation_carries_the_residual():
    q = 0.5 * u.ARCSEC
    spec = imu_errors.ImuSpec(gyro=imu_errors.SensorSpec(quantum=q))
    err = imu_errors.ImuErrors.fixed(1, spec=spec)
    dth = np.full((100000, 3), 7.3e-5 * DT) * np.array([1.0, -0.3, 2.2])
    out, _, st = imu_errors.corrupt(dth, dth, DT, err, 0, np.random.default_rng(0))
    assert np.all(np.abs(np.round(out / q) * q - out) < 1e-18)  # whole quanta
    err_sum = np.cumsum(out - dth, axis=0)
    assert np.max(np.abs(err_sum)) <= 0.5 * q * (1 + 1e-9)  # never more than half a quantum


def test_corruption_is_chunk_invariant():
    spec = imu_errors.ImuSpec.from_field_units(arw_dpsh=0.01, vrw_ug_rthz=10, gyro_gm_dph=0.01,
                                       accel_gm_ug=5, accel_quantum_mps=1e-6)
    err = imu_errors.draw(spec, [np.random.default_rng(9)])
    x = np.random.default_rng(1).normal(size=(5000, 3)) * 1e-3
    one = imu_errors.corrupt(x, x, DT, err, 0, np.random.default_rng(5))
    rng, st = np.random.default_rng(5), imu_errors.initial_state(err, 0)
    parts = [imu_errors.corrupt(x[a:b], x[a:b], DT, err, 0, rng, st) for a, b in [(0, 7), (7, 3000), (3000, 5000)]]
    np.testing.assert_array_equal(one[0], np.concatenate([p[0] for p in parts]))
    np.testing.assert_array_equal(one[1], np.concatenate([p[1] for p in parts]))
