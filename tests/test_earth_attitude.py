"""Earth model against published WGS-84 values; attitude against scipy's Rotation."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from insbench import attitude, earth


def test_radii_at_equator_and_pole():
    R_N, R_E = earth.radii(np.array([0.0, np.pi / 2]))
    assert R_N[0] == pytest.approx(earth.A * (1 - earth.E2), rel=1e-15)
    assert R_E[0] == pytest.approx(earth.A, rel=1e-15)
    # at the pole both radii equal a^2/b
    assert R_N[1] == pytest.approx(earth.A**2 / earth.B, rel=1e-12)
    assert R_E[1] == pytest.approx(earth.A**2 / earth.B, rel=1e-12)


def test_normal_gravity_published_values():
    # NIMA TR8350.2 table 4.1: equator 9.7803253359, pole 9.8321849378 m/s^2
    assert earth.gravity(0.0, 0.0) == pytest.approx(9.7803253359, abs=1e-10)
    assert earth.gravity(np.pi / 2, 0.0) == pytest.approx(9.8321849378, abs=1e-9)
    # free-air gradient about -3.086e-6 s^-2 at mid latitude
    grad = (earth.gravity(0.7, 100.0) - earth.gravity(0.7, 0.0)) / 100.0
    assert grad == pytest.approx(-3.086e-6, rel=3e-3)


def test_compiled_twin_matches():
    for lat, h in [(0.1, 0.0), (0.63, 120.0), (1.2, -30.0)]:
        R_N, R_E, g = earth.radii_gravity(np.sin(lat), h)
        assert (R_N, R_E) == pytest.approx(earth.radii(lat), rel=1e-15)
        assert g == pytest.approx(earth.gravity(lat, h), rel=1e-15)


@pytest.mark.parametrize("lat", [0.0, 0.3, 0.63, 1.2, -0.9])
def test_latitude_slopes_match_central_differences(lat):
    """dR_N/dL, dR_E/dL and dg_0/dL of the compiled kernel against the numpy formulas.

    Central differences with step e = 1e-4 rad: truncation e^2 |R^(3)|/6 < 1e-4 m/rad
    (|R^(3)| < 3e4 m), rounding 1e-16 R / e < 1e-5 m/rad, against slopes up to
    3 a e^2 = 1.3e5 m/rad, so 1e-8 of that; gravity alike (|g^(3)| < 0.2 m/s^2 gives
    3e-10 m/s^2/rad against slopes up to 0.05).
    """
    e = 1e-4
    R_N, R_E, g0, dR_N, dR_E, dg0 = earth.radii_gravity_slopes(np.sin(lat), np.cos(lat))
    assert (R_N, R_E) == pytest.approx(earth.radii(lat), rel=1e-15)
    assert g0 == pytest.approx(earth.gravity(lat, 0.0), rel=1e-15)
    (N1, E1), (N0, E0) = earth.radii(lat + e), earth.radii(lat - e)
    tol = 1e-8 * 3 * earth.A * earth.E2
    assert dR_N == pytest.approx((N1 - N0) / (2 * e), abs=tol)
    assert dR_E == pytest.approx((E1 - E0) / (2 * e), abs=tol)
    dg_ref = (earth.gravity(lat + e, 0.0) - earth.gravity(lat - e, 0.0)) / (2 * e)
    assert dg0 == pytest.approx(dg_ref, abs=1e-8 * 0.05)


def test_schuler_period_at_36deg():
    T = 2 * np.pi / earth.schuler_omega(np.radians(36.0)) / 60.0
    assert T == pytest.approx(84.4, abs=0.1)


def test_transport_rate_moving_north():
    # moving north at v: the frame rotates about -east at v/(R_N+h)
    w = earth.omega_en_n(0.5, 10.0, np.array([5.0, 0.0, 0.0]))
    assert w[1] == pytest.approx(-5.0 / (earth.radii(0.5)[0] + 10.0))
    assert w[0] == 0.0 and w[2] == 0.0


rng = np.random.default_rng(7)
ANGLES = np.column_stack([rng.uniform(-np.pi, np.pi, 200), rng.uniform(-1.5, 1.5, 200),
                          rng.uniform(-np.pi, np.pi, 200)])


def _scipy(yaw, pitch, roll):
    return Rotation.from_euler("ZYX", np.column_stack([yaw, pitch, roll]))


def test_euler_dcm_quat_against_scipy():
    y, p, r = ANGLES.T
    R = _scipy(y, p, r)
    np.testing.assert_allclose(attitude.euler_to_dcm(y, p, r), R.as_matrix(), atol=1e-14)
    q = attitude.euler_to_quat(y, p, r)
    qs = R.as_quat()[:, [3, 0, 1, 2]]
    np.testing.assert_allclose(q * np.sign(q[:, :1]), qs * np.sign(qs[:, :1]), atol=1e-14)
    np.testing.assert_allclose(attitude.quat_to_dcm(q), R.as_matrix(), atol=1e-14)
    q2 = attitude.dcm_to_quat(R.as_matrix())
    np.testing.assert_allclose(q2, qs * np.sign(qs[:, :1]), atol=1e-13)
    y2, p2, r2 = attitude.dcm_to_euler(R.as_matrix())
    np.testing.assert_allclose(np.column_stack([y2, p2, r2]), R.as_euler("ZYX"), atol=1e-12)


def test_rotvec_and_product_against_scipy():
    rv = rng.normal(size=(200, 3)) * np.array([[1.0], [1e-3], [1e-7], [3.0]] * 50)
    q = attitude.rotvec_to_quat(rv)
    qs = Rotation.from_rotvec(rv).as_quat()[:, [3, 0, 1, 2]]
    np.testing.assert_allclose(q, qs, atol=1e-15)
    np.testing.assert_allclose(attitude.quat_to_rotvec(q), Rotation.from_quat(qs[:, [1, 2, 3, 0]]).as_rotvec(),
                               atol=1e-13)
    a, b = Rotation.random(50, random_state=1), Rotation.random(50, random_state=2)
    qa, qb = a.as_quat()[:, [3, 0, 1, 2]], b.as_quat()[:, [3, 0, 1, 2]]
    np.testing.assert_allclose(attitude.quat_to_dcm(attitude.quat_mult(qa, qb)), (a * b).as_matrix(), atol=1e-14)


def test_attitude_error_convention():
    """C_computed = (I - [phi x]) C_true to first order; correction removes it exactly."""
    q_true = attitude.euler_to_quat(0.3, 0.1, -0.2)
    phi = np.array([2e-5, -1e-5, 3e-4])
    C_comp = (np.eye(3) - attitude.skew(phi)) @ attitude.quat_to_dcm(q_true)
    q_comp = attitude.dcm_to_quat(C_comp)
    np.testing.assert_allclose(attitude.attitude_error(q_comp, q_true), phi, rtol=0, atol=1e-7)
    q_fixed = attitude.apply_attitude_correction(q_comp, attitude.attitude_error(q_comp, q_true))
    np.testing.assert_allclose(attitude.attitude_error(q_fixed, q_true), 0.0, atol=1e-15)


def test_the_compiled_conversions_do_numpys_arithmetic():
    """The row loops of ``attitude`` against the same formulas written with numpy on (31, k)
    points (a filter's sigma points), small angles (the series branch), q and -q, broadcast
    products and leading axes: the product and the normalisation (only +, *, / and sqrt,
    correctly rounded everywhere) equal to the bit; the conversions through sin, cos and
    arctan2 within 2 ulp (a numpy with its own SIMD sin and cos may differ from the C
    library's in the last bit)."""
    rng = np.random.default_rng(5)
    p, q = rng.standard_normal((2, 31, 4))

    def product(p, q):
        pw, px, py, pz = np.moveaxis(p, -1, 0)
        qw, qx, qy, qz = np.moveaxis(q, -1, 0)
        return np.stack([pw * qw - px * qx - py * qy - pz * qz, pw * qx + px * qw + py * qz - pz * qy,
                         pw * qy - px * qz + py * qw + pz * qx, pw * qz + px * qy - py * qx + pz * qw], -1)
    assert np.array_equal(attitude.quat_mult(p, q), product(p, q))
    assert np.array_equal(attitude.quat_mult(p[0], q), product(p[0], q))  # broadcast
    assert np.array_equal(attitude.quat_mult(p.reshape(31, 1, 4), q[:5]), product(p.reshape(31, 1, 4), q[:5]))
    unit = q / np.sqrt(np.add.reduce(q * q, axis=-1, keepdims=True))
    assert np.array_equal(attitude.quat_normalize(q), unit)
    rv = rng.standard_normal((31, 3)) * np.r_[np.full(10, 1e-6), np.full(21, 1.0)][:, None]
    a = np.sqrt(np.add.reduce(rv * rv, axis=-1))
    series = a < 1e-4
    k = np.where(series, 0.5 - a**2 / 48, np.sin(0.5 * a) / a)
    w = np.where(series, 1.0 - a**2 / 8, np.cos(0.5 * a))
    np.testing.assert_allclose(attitude.rotvec_to_quat(rv), np.column_stack([w, rv * k[:, None]]),
                               rtol=4.5e-16, atol=0)
    signed = unit * np.where(unit[:, :1] < 0, -1.0, 1.0)
    s = np.sqrt(np.add.reduce(signed[:, 1:] ** 2, axis=-1))
    expected = signed[:, 1:] * (2.0 * np.arctan2(s, signed[:, 0]) / s)[:, None]
    np.testing.assert_allclose(attitude.quat_to_rotvec(q), expected, rtol=4.5e-16, atol=0)
    np.testing.assert_allclose(attitude.quat_to_rotvec(-q), expected, rtol=4.5e-16, atol=0)
    np.testing.assert_allclose(attitude.quat_to_rotvec(q.reshape(31, 1, 4))[:, 0], expected,
                               rtol=4.5e-16, atol=0)
