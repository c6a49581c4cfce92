"""Covariance analysis: exact discretisation, health checks, the paper's indices, Monte-Carlo."""

import json

import numpy as np
import pytest
from scipy import stats

from insbench import cli, units as u
from insbench.analysis import index
from insbench.estimation import covariance, errormodel
from insbench.ins import pipeline
from insbench.sensors.imu_errors import draw, ImuSpec, SensorSpec
from insbench.truth import trajectory, turntable
from insbench.truth.trajectory import Trajectory

from conftest import LAT, table4_motions

DAY = 86400.0


@pytest.fixture(scope="module")
def stationary():
    return Trajectory(table4_motions(LAT)["stationary"])


def _trms(res):
    return res.trms


# ------------------------------------------------------------------ discretisation

def test_van_loan_double_integrator():
    """x = (position, velocity) driven by white acceleration noise: Q_d in closed form."""
    dt, q = 2.5, 0.3
    F = np.array([[0.0, 1.0], [0.0, 0.0]])
    Q = np.diag([0.0, q])
    Phi, Qd = covariance.van_loan(F, Q, dt)
    np.testing.assert_allclose(Phi, [[1.0, dt], [0.0, 1.0]], rtol=1e-14)
    np.testing.assert_allclose(Qd, q * np.array([[dt**3 / 3, dt**2 / 2], [dt**2 / 2, dt]]), rtol=1e-12)


def test_van_loan_gauss_markov():
    """First-order Gauss-Markov: Phi = exp(-dt/tau), Q_d = sigma^2 (1 - exp(-2 dt/tau))."""
    tau, sigma, dt = 300.0, 2.0, 45.0
    Phi, Qd = covariance.van_loan(np.array([[-1 / tau]]), np.array([[2 * sigma**2 / tau]]), dt)
    assert Phi[0, 0] == pytest.approx(np.exp(-dt / tau), rel=1e-14)
    assert Qd[0, 0] == pytest.approx(sigma**2 * (1 - np.exp(-2 * dt / tau)), rel=1e-12)


def test_result_does_not_depend_on_the_step(stationary):
    """Exact discretisation: 1 s, 10 s and 60 s steps give the same covariance at common epochs."""
    spec = ImuSpec.from_field_units(gyro_bias_dph=0.0011, arw_dpsh=0.0011, accel_bias_ug=30,
                                    vrw_ug_rthz=20, gyro_gm_dph=0.001, gyro_gm_tau_s=1800)
    res = {s: covariance.analyse(stationary, spec, 6 * 3600.0, step=s) for s in (1.0, 10.0, 60.0)}
    ref = res[60.0]
    scale = np.sqrt(np.einsum("kii,kjj->kij", ref.P_ne, ref.P_ne)) + 1e-30  # sqrt(P_ii P_jj)
    for s in (1.0, 10.0):
        every = int(60 / s)
        # rounding only (21600 one-second steps accumulate ~1e-8): 1e-7 of the sigmas'
        # product; a first-order discretisation would be off by ~ step * Schuler rate ~ 1e-3
        assert np.all(np.abs(res[s].P_ne[::every] - ref.P_ne) <= 1e-7 * scale)
        np.testing.assert_allclose(res[s].var_phi[::every], ref.var_phi, rtol=1e-7, atol=1e-30)


# ------------------------------------------------------------------ health

def test_psd_and_symmetric_for_48h_all_error_states(stationary):
    spec = ImuSpec.from_field_units(
        gyro_bias_dph=0.0011, arw_dpsh=0.0011, gyro_gm_dph=0.0005, gyro_sf_ppm=5,
        gyro_misalignment_arcsec=3, accel_bias_ug=30, vrw_ug_rthz=10, accel_gm_ug=5,
        accel_sf_ppm=50, accel_misalignment_arcsec=10)
    res = covariance.analyse(stationary, spec, 2 * DAY, step=60.0, check_every=3600.0)
    assert res.layout.n == 9 + 2 * (3 + 3 + 3 + 6)
    assert len(res.P_full) == 48  # kept (and checked) every hour
    for t, P in res.P_full.items():
        assert np.array_equal(P, P.T)
        d = np.sqrt(np.diag(P))
        live = d > 0  # dh and dv_D are identically zero with the vertical channel held
        assert not np.any(P[~live]) and list(np.flatnonzero(~live)) == [errormodel.DH, errormodel.DVD]
        lam = np.linalg.eigvalsh(P[np.ix_(live, live)] / np.outer(d[live], d[live]))
        assert lam[0] > -1e-9, (t, lam[0])


def test_health_check_names_time_and_state():
    P = np.diag([1.0, 1.0, 1.0])
    P[0, 1] = P[1, 0] = 1.5  # correlation > 1: not PSD
    with pytest.raises(covariance.NumericalHealthError, match=r"t = 12\.0 s.*state (a|b)"):
        covariance.check_psd(P, 12.0, ["a", "b", "c"])
    P = np.eye(3)
    P[2, 2] = np.nan
    with pytest.raises(covariance.NumericalHealthError, match="not finite at t = 3.0 s.*state c"):
        covariance.check_psd(P, 3.0, ["a", "b", "c"])


def test_health_check_takes_round_off_on_an_exactly_known_state_and_still_catches_a_loss():
    """State c = 3a - b of two perfectly correlated states (a, b) = (0.7, 2.1) x, known
    exactly: its variance, computed by the propagation kernel, is round-off of either sign
    (-6.7e-16 here, from terms of 17.6).  Scaled by its own variance, as before, that is a
    loss; scaled by the kernel's round-off scale (the magnitude of the terms summed, 17.6)
    it is rounding and passes.  Real losses, with that same scale, are still refused: a
    variance below zero by 1e-6 of its scale, a correlation of 1 + 1e-6, and a state that
    never had a variance but has a covariance."""
    n, names = 9, list("abcdefghi")
    v = np.zeros(n)
    v[:2] = (0.7, 2.1)
    P = np.outer(v, v)
    Phi = np.eye(n)[None].copy()
    Phi[0, 2] = 0.0
    Phi[0, 2, :2] = (3.0, -1.0)
    scale, kept, kept_scale = np.diag(P).copy(), np.empty((1, n, n)), np.empty((1, n))
    covariance.propagate_recorded(P, Phi, np.zeros((1, n, n)), np.zeros(1, np.int64),
                          np.empty((1, covariance.N_REC)), np.array([1]), kept, 0, scale, kept_scale)
    assert P[2, 2] < 0 and abs(P[2, 2]) < 1e-15 * scale[2]  # the rounding this test is about
    np.testing.assert_array_equal(kept_scale[0], scale)
    assert scale[2] == pytest.approx((3 * 0.7 + 2.1) ** 2)
    with pytest.raises(covariance.NumericalHealthError, match="state c has variance"):
        covariance.check_psd(P, 5.0, names)  # each state scaled by its own variance
    covariance.check_psd(P, 5.0, names, scale=scale, steps=1)
    bad = P.copy()
    bad[2, 2] = -1e-6 * scale[2]
    with pytest.raises(covariance.NumericalHealthError, match=r"t = 5\.0 s.*mostly state c"):
        covariance.check_psd(bad, 5.0, names, scale=scale, steps=1)
    bad = P.copy()
    bad[0, 1] = bad[1, 0] = (1 + 1e-6) * np.sqrt(P[0, 0] * P[1, 1])
    with pytest.raises(covariance.NumericalHealthError, match="semi-definiteness"):
        covariance.check_psd(bad, 5.0, names, scale=scale, steps=1)
    bad = P.copy()
    bad[5, 0] = bad[0, 5] = 1e-20
    with pytest.raises(covariance.NumericalHealthError, match="state f has zero variance but a covariance with a"):
        covariance.check_psd(bad, 5.0, names, scale=scale, steps=1)


# ------------------------------------------------------------------ against the paper's indices

SPECS = {  # (gyro bias deg/h, ARW deg/sqrt(h), accel bias ug)
    "section 4": (0.0011, 0.0011, 30.0),
    "Figs 2-4": (0.001, 0.001, 50.0),
}


@pytest.mark.parametrize("name", SPECS)
def test_indices_against_covariance(stationary, name):
    """Corrected eqs (51)+(58), (58) and (48) against the covariance TRMS at 24 h, within 1 %.

    Figs 2-4 of the paper are these three comparisons (biases; biases with alignment
    errors; random walk); the section-4 spec is the paper's final one.
    """
    gb, arw, ab = SPECS[name]
    dw, q, df = gb * u.DPH, arw * u.DPSH, ab * u.UG
    both = ImuSpec.from_field_units(gyro_bias_dph=gb, arw_dpsh=arw, accel_bias_ug=ab)
    walk = ImuSpec.from_field_units(arw_dpsh=arw)
    bias = ImuSpec.from_field_units(gyro_bias_dph=gb, accel_bias_ug=ab)
    layout = errormodel.StateLayout.from_spec(bias)
    aligned = covariance.initial_covariance(layout, bias, covariance.independent_alignment_sigma(bias, LAT))
    got = {
        "eq51+eq58": _trms(covariance.analyse(stationary, both, DAY, 60.0)),
        "eq58": _trms(covariance.analyse(stationary, walk, DAY, 60.0)),
        "eq51": _trms(covariance.analyse(stationary, bias, DAY, 60.0)),
        "eq48": _trms(covariance.analyse(stationary, bias, DAY, 60.0, P0=aligned)),
    }
    want = {
        "eq51+eq58": index.rss(index.eq51(dw, df, LAT, DAY), index.eq58(q, LAT, DAY)),
        "eq58": index.eq58(q, LAT, DAY),
        "eq51": index.eq51(dw, df, LAT, DAY),
        "eq48": index.eq48(dw, df, LAT, DAY),
    }
    for key in got:
        assert got[key] == pytest.approx(want[key], rel=0.01), key


def test_eq51_as_printed_is_off():
    """Evidence for the eq (51) misprint: as printed it misses the covariance TRMS by > 3 %
    with the Figs 2-4 spec (the corrected form is within 1 %, test above)."""
    traj = Trajectory(table4_motions(LAT)["stationary"])
    bias = ImuSpec.from_field_units(gyro_bias_dph=0.001, accel_bias_ug=50)
    got = _trms(covariance.analyse(traj, bias, DAY, 60.0))
    printed = index.eq51(0.001 * u.DPH, 50 * u.UG, LAT, DAY, printed=True)
    assert abs(printed / got - 1) > 0.03


def test_accelerometer_bias_term_alone(stationary):
    """3 df^2 / w_s^4 (two axes) and not 3/2: accelerometer biases alone, 24 h."""
    spec = ImuSpec.from_field_units(accel_bias_ug=50)
    got = _trms(covariance.analyse(stationary, spec, DAY, 60.0))
    want = index.eq51(0.0, 50 * u.UG, LAT, DAY)
    assert got == pytest.approx(want, rel=0.01)


def test_short_time_random_walk(stationary):
    """sigma = g sqrt(Q) t^2.5 / sqrt(20) for t << Schuler period (the paper prints /20)."""
    spec = ImuSpec.from_field_units(arw_dpsh=0.001)
    res = covariance.analyse(stationary, spec, 60.0, step=1.0)
    t = 60.0
    q = 0.001 * u.DPSH
    # both horizontal axes tilt: each position sigma follows the single-axis law
    assert res.sigma["north"][-1] == pytest.approx(index.short_time_arw_sigma(q, LAT, t), rel=0.01)


# ------------------------------------------------------------------ the spec solver

def test_spec_solver_reproduces_the_paper():
    """48+58 gives the paper's 0.0011 (30 ug) and 0.00105 (50 ug) at its rounding (0.00005)."""
    for ab, paper in ((30, 0.0011), (50, 0.00105)):
        g, q = index.solve_spec(u.NMI, ab * u.UG, LAT, DAY, "48+58")
        assert g / u.DPH == pytest.approx(q / u.DPSH)
        assert round(g / u.DPH / 5e-5) * 5e-5 == pytest.approx(paper)
        # and the solution meets the target exactly
        assert index.rss(index.eq48(g, ab * u.UG, LAT, DAY), index.eq58(q, LAT, DAY)) == pytest.approx(u.NMI)


def test_the_text_method_does_not_reproduce_the_paper():
    """What the text says (eqs 51 and 58) gives 0.00115 for 30 ug, not the paper's 0.0011."""
    g, _ = index.solve_spec(u.NMI, 30 * u.UG, LAT, DAY, "51+58")
    assert round(g / u.DPH / 5e-5) * 5e-5 != pytest.approx(0.0011)


def test_spec_solver_refuses_impossible_target():
    with pytest.raises(ValueError, match="accelerometer bias alone"):
        index.solve_spec(100.0, 100 * u.UG, LAT, DAY)


def test_indices_of_a_spec_object():
    """The indices of an ImuSpec are those of its per-axis values: the spec the solver returns
    meets the target through ``combined_trms``; a spec whose axes differ is refused (the
    closed forms assume every axis alike)."""
    g, q = index.solve_spec(u.NMI, 30 * u.UG, LAT, DAY, "48+58")
    spec = ImuSpec(gyro=SensorSpec(bias=g, noise=q), accel=SensorSpec(bias=30 * u.UG))
    assert index.combined_trms(spec, LAT, DAY) == pytest.approx(u.NMI, rel=1e-10)
    assert index.indices(spec, LAT, DAY)["eq48_rss_eq58_nmi"] == pytest.approx(1.0, rel=1e-10)
    skewed = ImuSpec(gyro=SensorSpec(bias=[g, g, 2 * g], noise=q))
    with pytest.raises(ValueError, match="same gyro bias on every axis"):
        index.combined_trms(skewed, LAT, DAY)


# ------------------------------------------------------------------ Monte-Carlo

def test_covariance_against_monte_carlo(stationary):
    """200 runs, 6 h at 10 Hz, biases + ARW + VRW drawn per run: the sample second moment of
    the north and east errors at 2, 4 and 6 h lies within chi-square bounds.

    The errors have zero mean, so sum(x^2)/sigma^2 ~ chi2(200).  Six comparisons at an
    overall false-alarm rate of 1e-3 (Bonferroni): each two-sided at 1.67e-4.
    """
    runs, rate, hours = 200, 10.0, 6
    spec = ImuSpec.from_field_units(gyro_bias_dph=0.003, arw_dpsh=0.003, accel_bias_ug=50,
                                    vrw_ug_rthz=30)
    rngs = [np.random.default_rng(s) for s in np.random.SeedSequence(2026).spawn(runs)]
    errors = draw(spec, rngs)
    batch = pipeline.Batch(stationary, errors, rngs, 1.0 / rate, out_every=int(rate * 600))
    truth, nav = pipeline.simulate(batch, hours * 3600.0, chunk_s=3600.0)
    err = pipeline.nav_errors(truth, nav)
    res = covariance.analyse(stationary, spec, hours * 3600.0, step=60.0)
    alpha = 1e-3 / 6
    lo, hi = stats.chi2.ppf([alpha / 2, 1 - alpha / 2], runs)
    for hour in (2, 4, 6):
        i = np.searchsorted(truth[:, trajectory.T], hour * 3600.0)
        k = np.searchsorted(res.t, hour * 3600.0)
        for axis, j in (("north", 0), ("east", 1)):
            ratio = np.sum(err[axis][:, i] ** 2) / res.P_ne[k, j, j]
            assert lo < ratio < hi, (hour, axis, ratio / runs)


# ------------------------------------------------------------------ command line

def test_cli_index_json(capsys):
    assert cli.main(["index", "--lat-deg", "36", "--hours", "24", "--accel-bias-ug", "30",
                     "--gyro-bias-dph", "0.0011", "--arw-dpsh", "0.0011", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    for key in ("eq48_nmi", "eq51_nmi", "eq58_nmi", "eq48_rss_eq58_nmi", "eq51_rss_eq58_nmi",
                "eq51_nmi_as_printed"):
        assert key in out
    assert out["eq48_rss_eq58_nmi"] == pytest.approx(
        index.rss(index.eq48(0.0011 * u.DPH, 30 * u.UG, LAT, DAY), index.eq58(0.0011 * u.DPSH, LAT, DAY)) / u.NMI)


def test_cli_spec_json(capsys):
    assert cli.main(["spec", "--target-nmi", "1", "--hours", "24", "--lat-deg", "36",
                     "--accel-bias-ug", "50", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["gyro_bias_dph_paper_rounding"] == pytest.approx(0.00105)
    assert out["arw_dpsh"] == out["gyro_bias_dph"]


def test_cli_covariance_json(capsys):
    assert cli.main(["covariance", "--hours", "24", "--step-s", "60", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["trms_nmi"] == pytest.approx(out["index_nmi"], rel=0.01)


def _exit_code(argv):
    try:
        return cli.main(argv)
    except SystemExit as e:
        return e.code


@pytest.mark.parametrize("argv", [
    ["spec", "--target-nmi", "-1"],
    ["index", "--lat-deg", "95"],
    ["covariance", "--step-s", "7"],
    ["spec", "--target-nmi", "0.01", "--accel-bias-ug", "100"],
    ["index", "--gyro-bias-dph", "nan"],
])
def test_cli_bad_input_one_line(argv, capsys):
    assert _exit_code(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "error" in err


def test_block_van_loan_equals_full(stationary):
    """The reduced Van Loan (driven block only) gives the full Van Loan's Phi and Q_d."""
    spec = ImuSpec.from_field_units(
        gyro_bias_dph=0.0011, arw_dpsh=0.0011, gyro_gm_dph=0.0005, gyro_sf_ppm=5,
        accel_bias_ug=30, vrw_ug_rthz=10, accel_gm_ug=5, accel_misalignment_arcsec=10)
    layout = errormodel.StateLayout.from_spec(spec)
    traj = Trajectory(table4_motions(LAT)["10kn_sea_state"])
    kin = errormodel.KinematicsStream(traj, 10.0).next(5)
    F = errormodel.system_matrices(layout, kin, spec)
    Q = errormodel.process_noise(layout, kin, spec)
    Phi, Qd = covariance.van_loan(F, Q, 10.0)
    Phi_b, Qd_b = covariance.van_loan_blocks(F, Q, 10.0, layout.driven)
    np.testing.assert_allclose(Phi_b, Phi, rtol=1e-12, atol=1e-12)  # entries up to g dt ~ 100
    # relative to sqrt(Qd_ii Qd_jj); the constants' Qd is zero in theory, rounding in the
    # full Van Loan leaves ~1e-12 of the largest variance there
    d = np.einsum("kii->ki", Qd)
    d = d + 1e-12 * d.max(axis=1, keepdims=True)
    assert np.all(np.abs(Qd_b - Qd) <= 1e-10 * np.sqrt(d[:, :, None] * d[:, None, :]))


def _step_means_by_matrices(dtheta, dv, truth, sub, m, table_frame=None):
    """``KinematicsStream``'s step means as stacked matrix products (the formulation the
    compiled ``errormodel._step_means`` replaced): midpoint attitude, table frame, means."""
    from insbench import earth
    from insbench.attitude import skew
    C_end = Trajectory.records_dcm(truth)
    w_in = earth.omega_ie_n(truth[:, trajectory.LAT]) + earth.omega_en_n(
        truth[:, trajectory.LAT], truth[:, trajectory.H], truth[:, trajectory.VEL])
    C = C_end - 0.5 * C_end @ skew(dtheta) + 0.5 * skew(w_in * sub) @ C_end
    w, f = dtheta / sub, dv / sub
    if table_frame is not None:
        C_bi, omega_bi_i = table_frame
        C = C @ C_bi
        w = np.einsum("kji,kj->ki", C_bi, w) + omega_bi_i
        f = np.einsum("kji,kj->ki", C_bi, f)

    def mean(x):
        return x.reshape((-1, m) + x.shape[1:]).mean(axis=1)
    return dict(C_bn=mean(C), f_n=mean(np.einsum("kij,kj->ki", C, f)),
                W_g=mean(C[:, :, :, None] * w[:, None, None, :]),
                W_a=mean(C[:, :, :, None] * f[:, None, None, :]),
                C2_bn=mean(np.einsum("kij,klj->kjil", C, C)))


@pytest.mark.parametrize("motion, table", [("10kn_sea_state", False), ("10kn_180deg_in_1h", False),
                                           ("stationary", True)])
def test_the_step_means_are_those_of_the_matrix_products(motion, table):
    """The compiled step means of the attitude terms F is built from (midpoint C_bn, C f,
    C w^T, C f^T, the column moments) against the same quantities by stacked numpy products
    on the same sub-samples: the rolling ship, a turning ship, the IMU on a dual-axis
    table through its slews.  Both sum 100 terms of rounding 1e-16 each, so they agree to
    1e-13 of each quantity's largest entry."""
    from insbench.truth.ideal_imu import TruthStream
    traj = Trajectory(table4_motions(LAT)[motion])
    sched = None if not table else turntable.indexed(turntable.dual_axis_positions(16), 30.0,
                                                         np.radians(10.0), np.radians(10.0))
    step, sub_dt, t0 = 10.0, 0.1, 200.0
    stream = errormodel.KinematicsStream(traj, step, t0, sub_dt, sched)
    kin = stream.next(40)
    m = stream.m
    ts = TruthStream(traj, stream.sub)
    ts.next(int(round(t0 / stream.sub)))
    dtheta, dv, truth = ts.next(40 * m)
    frame = None if sched is None else sched.frame(t0 + stream.sub * (np.arange(40 * m) + 0.5))
    ref = _step_means_by_matrices(dtheta, dv, truth, stream.sub, m, frame)
    for name, value in ref.items():
        np.testing.assert_allclose(getattr(kin, name), value, rtol=0,
                                   atol=1e-13 * np.abs(value).max(), err_msg=name)


def test_layout_has_only_the_states_the_spec_needs():
    spec = ImuSpec.from_field_units(gyro_bias_dph=0.001, accel_sf_ppm=20)
    layout = errormodel.StateLayout.from_spec(spec)
    assert [b[0] for b in layout.blocks] == ["b_g", "sf_a"]
    assert layout.n == 15 and layout.names[9:] == ["b_g_x", "b_g_y", "b_g_z",
                                                   "sf_a_x", "sf_a_y", "sf_a_z"]
    assert layout["sf_a"] == slice(12, 15)
    with pytest.raises(KeyError, match="ma_g"):
        layout["ma_g"]
