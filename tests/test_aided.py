"""Aided navigation through the filter interface: the alignment's filter carries on with the
simulated GNSS after the alignment, through an outage and its recovery.

Tolerances: the Monte-Carlo RMS of a position error against the filter's own sigma, from
N runs and two axes pooled (2N squared errors of one epoch): the relative standard error of
an RMS from n samples is 1 / sqrt(2 n), 3.2 % for N = 250, so the 10 % asked is 3.2 standard
errors.
"""

import numpy as np
import pytest

from insbench import earth
from insbench.estimation import alignment, measurements
from insbench.runs import run
from insbench.sensors import aids, imu_errors
from insbench.sensors.imu_errors import ImuSpec
from insbench.timing import Timing
from insbench.truth.motions import after_alignment
from insbench.truth.trajectory import MotionProfile, Trajectory

from conftest import LAT

CONFIG = alignment.AlignmentConfig(duration=600.0, coarse=300.0, filter_states=None)


class ToldGnss(measurements.GnssPosition):
    """A noiseless record, with a filter told 1 cm (R must be positive)."""

    @property
    def R(self):
        return np.diag([0.01**2] * 3)


def _runs(spec, gnss, hours, runs, rate_hz, interval, seed=0, told=None):
    traj = Trajectory(after_alignment(MotionProfile(lat=LAT), CONFIG.duration))
    timing = Timing.for_alignment(CONFIG, 1.0 / rate_hz, 60.0, hours * 3600.0)
    ss = np.random.SeedSequence(seed).spawn(runs)
    imu = [np.random.default_rng(s.spawn(3)[0]) for s in ss]
    aid = [np.random.default_rng(s.spawn(3)[1]) for s in ss]
    recs = [aids.simulate_gnss(gnss, traj, np.random.default_rng(s.spawn(3)[2]), CONFIG.duration,
                               CONFIG.duration + hours * 3600.0) for s in ss]
    model = told or measurements.GnssPosition
    return run.align_and_navigate(traj, spec, imu_errors.draw(spec, imu), imu, aid, CONFIG, timing,
                                  navigation_aids=lambda r, lay: [model(lay, recs[r])],
                                  navigation_interval=interval)


def test_perfect_imu_and_gnss_stay_on_the_truth():
    """Perfect sensors, a noiseless GNSS: 6 h of aided navigation keep the INS within 1 mm of
    the truth (the integrator alone drifts 1e-6 m), the attitude within 1e-9 rad: the filter
    does not pull the INS off."""
    res = _runs(ImuSpec(), aids.GnssSpec(sigma_white=(0.0, 0.0, 0.0)), 6.0, 1, 10.0, 1.0,
                told=ToldGnss)
    e = res.errors()
    assert np.max(e["radial"]) < 1e-3 and np.max(np.abs(e["phi"])) < 1e-9
    assert res.nav_var.shape == (1, 361, 9)


@pytest.fixture(scope="module")
def outage():
    """250 runs: the paper's section-4 errors (every term estimated), GNSS at 0.2 Hz (3 m
    white per axis), 40 min of navigation with no GNSS from 10 to 30 min."""
    spec = ImuSpec.from_field_units(gyro_bias_dph=0.0011, arw_dpsh=0.0011, accel_bias_ug=30)
    window = (CONFIG.duration + 600.0, CONFIG.duration + 1800.0)
    gnss = aids.GnssSpec(rate_hz=0.2, sigma_white=(3.0, 3.0, 3.0), outages=aids.Outages((window,)))
    return _runs(spec, gnss, 40 / 60, 250, 20.0, 5.0, seed=11), window


def _rms_vs_sigma(res, t):
    k = int(np.argmin(np.abs(res.truth[:, 0] - t)))
    e = res.errors()
    lat = res.truth[k, 1]
    R_N, R_E = earth.radii(lat)
    sig_n = np.sqrt(res.nav_var[:, k, 0]) * R_N
    sig_e = np.sqrt(res.nav_var[:, k, 1]) * R_E * np.cos(lat)
    rms = np.sqrt(np.mean(np.concatenate([e["north"][:, k] ** 2, e["east"][:, k] ** 2])))
    sigma = np.sqrt(np.mean(np.concatenate([sig_n**2, sig_e**2])))
    return rms, sigma


def test_the_filter_is_honest_through_an_outage_and_its_recovery(outage):
    """Monte-Carlo RMS of the horizontal position error against the filter's own sigma,
    within 10 %: before the outage, at its end (the error grown by the INS alone), and
    10 min after the GNSS is back."""
    res, (a, b) = outage
    for t in (a - 60.0, b, b + 600.0):
        rms, sigma = _rms_vs_sigma(res, t)
        assert rms == pytest.approx(sigma, rel=0.10), (t, rms, sigma)
    grown, _ = _rms_vs_sigma(res, b)
    before, _ = _rms_vs_sigma(res, a - 60.0)
    assert grown > 3 * before  # the outage matters


def test_no_gnss_update_inside_the_outage(outage):
    """Inside the window [a, b) the filter only predicts: its position variance grows at every
    record there; at b the GNSS is back and the variance falls."""
    res, (a, b) = outage
    t = res.truth[:, 0]
    inside = (t > a) & (t < b)
    var = res.nav_var[0, :, 0]
    assert inside.sum() == 19 and np.all(np.diff(var[inside]) > 0)
    back = np.flatnonzero(t >= b)[0]
    assert t[back] == b and var[back] < 0.01 * var[back - 1]
