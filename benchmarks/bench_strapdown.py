"""Strapdown throughput: one run (1 core), a 64-run batch (2 cores), compile time,
against pyins (python-ins) and a naive numpy per-step loop on the same increments.

    python benchmarks/bench_strapdown.py [--runs 64] [--hours 24]
"""

import sys
from concurrent.futures import ThreadPoolExecutor

from _common import batch_args, cold_numba_cache, emit, timed

cold_numba_cache()

import numpy as np  # noqa: E402

from insbench import attitude, earth, units  # noqa: E402
from insbench.ins import strapdown  # noqa: E402
from insbench.truth import trajectory  # noqa: E402
from insbench.truth.ideal_imu import TruthStream  # noqa: E402

LAT = 36 * units.DEG
DT = 0.01


def naive_step(x, a, u, dt):
    """The same mechanization written plainly with numpy arrays, one Python step per sample."""
    q, v, lat, lon, h = x["q"], x["v"], x["lat"], x["lon"], x["h"]
    R_N, R_E = earth.radii(lat)
    w_in = earth.omega_ie_n(lat) + earth.omega_en_n(lat, h, v)
    zeta = w_in * dt
    C = attitude.quat_to_dcm(q)
    dv_b = u + 0.5 * np.cross(a, u)
    dv_n = C @ dv_b - 0.5 * np.cross(zeta, C @ dv_b)
    g = np.array([0.0, 0.0, earth.gravity(lat, h)])
    v_new = v + dv_n + (g - np.cross(2 * earth.omega_ie_n(lat) + earth.omega_en_n(lat, h, v), v)) * dt
    v_new[2] = 0.0
    x["lat"] = lat + 0.5 * (v[0] + v_new[0]) * dt / (R_N + h)
    x["lon"] = lon + 0.5 * (v[1] + v_new[1]) * dt / ((R_E + h) * np.cos(lat))
    x["q"] = attitude.quat_normalize(attitude.quat_mult(attitude.rotvec_to_quat(-zeta),
                                                        attitude.quat_mult(q, attitude.rotvec_to_quat(a))))
    x["v"] = v_new


def pyins_run(dtheta, dv, x0):
    import pandas as pd
    from pyins import strapdown as ps
    n = dtheta.shape[0]
    t = np.arange(n + 1) * DT
    imu = pd.DataFrame(np.vstack([np.zeros((1, 6)), np.hstack([dtheta, dv])]), index=t,
                       columns=ps.GYRO_COLS + ps.ACCEL_COLS)
    pva = pd.Series({"lat": np.degrees(x0[strapdown.LAT]), "lon": 0.0, "alt": 0.0, "VN": 0.0,
                     "VE": 0.0, "VD": 0.0, "roll": 0.0, "pitch": 0.0, "heading": 0.0})
    integ = ps.Integrator(pva, with_altitude=False)
    _, wall = timed(lambda: integ.integrate(ps.compute_increments_from_imu(imu, "increment")))
    end = integ.trajectory.iloc[-1]
    R_N, R_E = earth.radii(LAT)
    err = np.hypot(np.radians(end.lat) - LAT, np.radians(end.lon) * np.cos(LAT)) * R_N
    return n / wall, float(err)


def main():
    args, n = batch_args(dt=DT)
    traj = trajectory.Trajectory(trajectory.MotionProfile(lat=LAT))
    (dtheta, dv, _), t_gen = timed(TruthStream(traj, DT).next, n)
    x0 = strapdown.initial_state(LAT, 0.0, 0.0, [0, 0, 0], [1.0, 0, 0, 0])
    out_every = 6000
    out = np.empty((strapdown.n_records(0, n, out_every), strapdown.N_OUT))

    # compile (cold cache), then one run on one core
    _, t_compile = timed(strapdown.integrate, x0.copy(), dtheta[:10], dv[:10], DT, out_every, out)
    x = x0.copy()
    _, t_single = timed(strapdown.integrate, x, dtheta, dv, DT, out_every, out)
    drift = float(np.hypot((x[strapdown.LAT] - LAT) * earth.radii(LAT)[0],
                           x[strapdown.LON] * earth.radii(LAT)[1] * np.cos(LAT)))

    # batch: one scalar kernel per run on a pool of 2 threads, 1 h chunks (streaming)
    xs = np.tile(x0, (args.runs, 1))
    outs = np.empty((args.runs, out.shape[0], strapdown.N_OUT))
    chunk = 360000

    def one(r):
        io = 0
        for k in range(0, n, chunk):
            m = strapdown.n_records(k, min(chunk, n - k), out_every)
            strapdown.integrate(xs[r], dtheta[k:k + chunk], dv[k:k + chunk], DT, out_every,
                                outs[r, io:io + m])
            io += m

    with ThreadPoolExecutor(2) as pool:
        _, t_batch = timed(lambda: list(pool.map(one, range(args.runs))))
    assert np.array_equal(xs[0], x), "batch and single run differ"

    # baselines on a shorter span
    n_py = min(n, 360000)
    pyins_sps, pyins_err = None, None
    try:
        pyins_sps, pyins_err = pyins_run(dtheta[:n_py], dv[:n_py], x0)
    except ImportError:
        print("pyins not installed (pip install -e '.[bench]'); skipped", file=sys.stderr)
    n_naive = 3000
    xn = {"q": np.array([1.0, 0, 0, 0]), "v": np.zeros(3), "lat": LAT, "lon": 0.0, "h": 0.0}
    _, t_naive = timed(lambda: [naive_step(xn, dtheta[k], dv[k], DT) for k in range(n_naive)])

    fig = dict(
        samples=n, hours=args.hours, rate_hz=1 / DT, runs=args.runs,
        compile_s=round(t_compile, 3),
        samples_per_s_single=n / t_single,
        ns_per_sample_single=1e9 * t_single / n,
        samples_per_s_batch=args.runs * n / t_batch,
        batch_wall_s=round(t_batch, 2),
        pyins_samples_per_s=pyins_sps, pyins_span_samples=n_py, pyins_drift_1h_m=pyins_err,
        naive_numpy_samples_per_s=n_naive / t_naive,
        truth_generation_s=round(t_gen, 2),
        drift_24h_m=drift,
    )
    print(f"one run : {fig['samples_per_s_single']:.3g} samples/s ({fig['ns_per_sample_single']:.1f} ns)")
    print(f"batch {args.runs}: {fig['samples_per_s_batch']:.3g} samples/s on 2 threads")
    print(f"compile : {t_compile:.2f} s (cold cache)")
    print(f"pyins   : {pyins_sps and f'{pyins_sps:.3g}'} samples/s end to end ({n_py} samples)")
    print(f"numpy   : {fig['naive_numpy_samples_per_s']:.3g} samples/s (per-step Python loop)")
    print(f"drift   : {drift:.3e} m after {args.hours:g} h, perfect sensors, stationary 36 deg N")
    emit(fig)


if __name__ == "__main__":
    main()
