"""Trajectory propagation and exact IMU increments, against independent computations."""

import numpy as np
import pytest
from scipy import integrate, optimize

from insbench import attitude, earth, units as u
from insbench.truth import trajectory
from insbench.truth.ideal_imu import TruthStream

LAT = 36 * u.DEG


def test_segments_compile_to_continuous_pieces():
    traj = trajectory.Trajectory(trajectory.MotionProfile(lat=LAT, heading=0.1, heading_segments=(
        trajectory.Repeat((trajectory.Hold(100.0), trajectory.TurnBy(-90 * u.DEG, 13 * u.DEG)), 3),
        trajectory.Swing(30 * u.DEG, 800.0, 1000.0))))
    p = traj.heading_pieces
    assert np.all(p[1:, 0] == p[:-1, 1])  # contiguous
    turn = 90 / 13
    assert p[1, 1] - p[1, 0] == pytest.approx(turn)
    t_swing = 3 * (100 + turn)
    yaw = traj.at(np.array([t_swing, t_swing + 200.0, t_swing + 600.0, t_swing + 800.0]))[:, trajectory.YAW]
    base = 0.1 - 3 * np.pi / 2
    np.testing.assert_allclose(yaw, base + np.radians([0, 30, -30, 0]), atol=1e-12)


def test_rhumb_line_east_keeps_latitude():
    s, t = 10 * u.KNOT, 3600.0
    truth = trajectory.Trajectory(trajectory.MotionProfile(lat=LAT, heading=np.pi / 2, speed=s)).at([t])[0]
    assert truth[trajectory.LAT] == pytest.approx(LAT, abs=1e-15)
    R_E = earth.radii(LAT)[1]
    assert truth[trajectory.LON] == pytest.approx(s * t / (R_E * np.cos(LAT)), rel=1e-12)


def test_meridian_arc_north():
    """Sailing north for 24 h covers a meridian arc of length s t (quadrature of R_N)."""
    s, t = 10 * u.KNOT, 86400.0
    lat = trajectory.Trajectory(trajectory.MotionProfile(lat=LAT, speed=s)).at([t], max_step=10.0)[0, trajectory.LAT]
    arc = lambda L: integrate.quad(lambda x: earth.radii(x)[0], LAT, L, epsabs=1e-9)[0] - s * t
    assert lat == pytest.approx(optimize.brentq(arc, LAT, LAT + 0.1, xtol=1e-15), abs=2e-12)


# --- increments against finite differences of the truth, integrated by quad ---

PROFILE = trajectory.MotionProfile(
    lat=LAT, heading=0.3, speed=10 * u.KNOT,
    heading_segments=(trajectory.Hold(5.003), trajectory.TurnBy(90 * u.DEG, 13 * u.DEG)),
    speed_segments=(trajectory.Hold(7.0), trajectory.Accelerate(2 * u.KNOT, 20.0)),
    sea=trajectory.SeaState(roll=(trajectory.Sinusoid(5 * u.DEG, 10.0),), pitch=(trajectory.Sinusoid(2 * u.DEG, 7.0, 0.4),),
                    heave=(trajectory.Sinusoid(1.0, 8.0, 1.0),)))


BREAKS = (5.003, 5.003 + 90 / 13, 7.0)  # where PROFILE's rates jump


def _rates_by_differences(traj, t, eps=1e-5):
    """omega_ib_b and f_b at t from finite differences of the true attitude and velocity.

    Second-order differences, central away from the breakpoints and one-sided
    (never straddling a rate jump) within 2 eps of one.
    """
    side = 0
    for b in BREAKS:
        if abs(t - b) < 2 * eps:
            side = 1 if t > b else -1
    off = np.array([-eps, 0.0, eps]) if side == 0 else side * np.array([0.0, eps, 2 * eps])
    w = np.array([-0.5, 0.0, 0.5]) if side == 0 else side * np.array([-1.5, 2.0, -0.5])
    order = np.argsort(off)
    rec = np.empty((3, len(trajectory.TRUTH_COLUMNS)))
    rec[order] = traj.at(t + off[order], max_step=0.05)
    C = attitude.euler_to_dcm(rec[:, trajectory.YAW], rec[:, trajectory.PITCH], rec[:, trajectory.ROLL])
    i0 = 1 if side == 0 else 0  # the stencil point at t
    W = C[i0].T @ np.tensordot(w, C, axes=1) / eps  # [omega_nb_b x]
    w_nb = np.array([W[2, 1], W[0, 2], W[1, 0]])
    lat, h, v = rec[i0, trajectory.LAT], rec[i0, trajectory.H], rec[i0, trajectory.VN:trajectory.VD + 1]
    w_ie, w_en = earth.omega_ie_n(lat), earth.omega_en_n(lat, h, v)
    vdot = w @ rec[:, trajectory.VN:trajectory.VD + 1] / eps
    f_n = vdot + np.cross(2 * w_ie + w_en, v) - np.array([0, 0, earth.gravity(lat, h)])
    return np.concatenate([w_nb + C[i0].T @ (w_ie + w_en), C[i0].T @ f_n])


@pytest.mark.parametrize("k", [1, 500, 700, 1191, 1192, 2000])
def test_increments_match_quadrature_of_differenced_truth(k):
    """Sample intervals of 10 ms, including those holding the turn's start (5.003 s) and end."""
    dt = 0.01
    traj = trajectory.Trajectory(PROFILE)
    dtheta, dv, _ = TruthStream(traj, dt).next(k + 1)
    a, b = k * dt, (k + 1) * dt
    pts = [p for p in BREAKS if a < p < b]
    ref = [integrate.quad(lambda t: _rates_by_differences(traj, t)[i], a, b, points=pts or None,
                          epsabs=1e-15, epsrel=1e-11, limit=200)[0] for i in range(6)]
    # reference error over dt = 10 ms: rounding 1e-16/eps ~ 1e-11 per unit rate and
    # truncation eps^2 * (third derivative) / 3 < 1e-10, so < 1e-12 rad and 1e-11 m/s
    np.testing.assert_allclose(dtheta[k], ref[:3], rtol=0, atol=1e-12)
    np.testing.assert_allclose(dv[k], ref[3:], rtol=0, atol=1e-11)


def test_truth_records_do_not_depend_on_chunking():
    traj = trajectory.Trajectory(PROFILE)
    one = TruthStream(traj, 0.01, out_every=7)
    d1, v1, t1 = one.next(3000)
    many = TruthStream(traj, 0.01, out_every=7)
    parts = [many.next(n) for n in (1, 999, 13, 1987)]
    np.testing.assert_array_equal(d1, np.concatenate([p[0] for p in parts]))
    np.testing.assert_array_equal(v1, np.concatenate([p[1] for p in parts]))
    np.testing.assert_array_equal(t1, np.concatenate([p[2] for p in parts]))
    assert t1[0, trajectory.T] == pytest.approx(0.07)


# --- the compiled fast paths against plain numpy evaluations ---

def test_trigonometry_near_an_anchor_is_within_rounding():
    """sin/cos from an anchor agree with libm to 1 ulp of 1, and the anchor moves when the
    angle is more than NEAR from it."""
    from numba import njit

    @njit
    def near(x_a, d):
        out = np.empty((d.size, 2))
        tab = np.array([[x_a, np.sin(x_a), np.cos(x_a)]])
        for i in range(d.size):
            out[i, 0], out[i, 1] = trajectory._sincos_at(tab, 0, x_a + d[i])
            tab[0] = [x_a, np.sin(x_a), np.cos(x_a)]  # back to the anchor under test
        return out

    rng = np.random.default_rng(7)
    for x_a in rng.uniform(-7.0, 7.0, 50):
        d = np.concatenate([rng.uniform(-trajectory.NEAR, trajectory.NEAR, 500), [3 * trajectory.NEAR, -0.5]])
        got = near(x_a, d)
        # four products and three sums, each rounded once: about 1 ulp of 1
        np.testing.assert_allclose(got[:, 0], np.sin(x_a + d), rtol=0, atol=np.spacing(1.0))
        np.testing.assert_allclose(got[:, 1], np.cos(x_a + d), rtol=0, atol=np.spacing(1.0))


def _reference_increments(lat_a, t_a, t_b, psi, psi_dot, speed, h):
    """Two-point Gauss-Legendre increments over [t_a, t_b] of a level ship, in plain numpy.

    psi(t) [rad], psi_dot [rad/s] constant, speed [m/s] constant: the ship's own closed
    forms; latitude at the nodes to first order from lat_a; Earth model from
    insbench.earth's numpy functions (no anchors, no compiled code).
    """
    m, hw = (t_a + t_b) / 2, (t_b - t_a) / 2
    dtheta, dv = np.zeros(3), np.zeros(3)
    for tn in (m - hw / np.sqrt(3), m + hw / np.sqrt(3)):
        yaw = psi(tn)
        v = speed * np.array([np.cos(yaw), np.sin(yaw), 0.0])
        a = speed * psi_dot * np.array([-np.sin(yaw), np.cos(yaw), 0.0])
        lat = lat_a + (tn - t_a) * v[0] / (earth.radii(lat_a)[0] + h)
        w_ie, w_en = earth.omega_ie_n(lat), earth.omega_en_n(lat, h, v)
        C = attitude.euler_to_dcm(yaw, 0.0, 0.0)
        f_n = a + np.cross(2 * w_ie + w_en, v) - np.array([0.0, 0.0, earth.gravity(lat, h)])
        dtheta += hw * (C.T @ (w_ie + w_en) + np.array([0.0, 0.0, psi_dot]))
        dv += hw * (C.T @ f_n)
    return dtheta, dv


@pytest.mark.parametrize("label, t_first", [("hold", 71990.0), ("turn", 72003.0)])
def test_late_increments_match_plain_numpy(label, t_first):
    """After 20 h at 10 kn, in a hold and inside a 13 deg/s turn (anchors moving every few
    samples), the stream's increments equal a plain evaluation of the same quadrature.

    Differences are rounding only: yaw enters through angles of ~1 rad (ulp 2e-16) and
    multiplies |f| dt ~ 0.1 m/s, so 1e-16 m/s per term; the tolerance 1e-15 m/s and
    1e-17 rad (dtheta <= 2.3e-3 rad, ulp 4e-19) leaves room for a few roundings.
    """
    dt, s, psi0, rate, t_turn = 0.01, 10 * u.KNOT, 0.3, 13 * u.DEG, 72000.0
    traj = trajectory.Trajectory(trajectory.MotionProfile(lat=LAT, heading=psi0, speed=s, heading_segments=(
        trajectory.Hold(t_turn), trajectory.TurnBy(90 * u.DEG, 13 * u.DEG))))
    k0 = int(round(t_first / dt))
    ts = TruthStream(traj, dt, out_every=k0)
    ts.next(k0)  # truth at the end of sample k0 - 1 = the start of sample k0
    ts.out_every = 1
    dtheta, dv, truth = ts.next(40)
    lat_start = np.concatenate([[np.nan], truth[:-1, trajectory.LAT]])
    in_turn = label == "turn"
    psi = (lambda t: psi0 + rate * (t - t_turn)) if in_turn else (lambda t: psi0)
    for k in range(1, 40):
        t_a, t_b = (k0 + k) * dt, (k0 + k + 1) * dt  # the stream's sample times
        ref = _reference_increments(lat_start[k], t_a, t_b, psi, rate * in_turn, s, 0.0)
        np.testing.assert_allclose(dtheta[k], ref[0], rtol=0, atol=1e-17)
        np.testing.assert_allclose(dv[k], ref[1], rtol=0, atol=1e-15)
