"""The compiled ES-KF's update per call, against the matrix-product form it replaced, in one
run: ``filters.kf_update`` (the Joseph form over H's nonzeros, S^-1 by Cholesky) and the NIS
of one aid (``filters.cholesky_solve_rows``); and ``filters.kf_predict`` (numba's BLAS
products, as filterpy's) against a loop over Phi's nonzeros (not used: it changes the
round-off against the driven filter; see its docstring).

    python benchmarks/bench_filter_kernels.py [--calls 200000]

The case: the 15-state model (navigation, gyro and accelerometer biases) of the section-4
IMU at rest at 36 deg, its Phi and Q_d over a 1 s interval (``Interval.model_at``, as the
aided navigation has them), a GNSS position update (3 rows, H from
``measurements.measure_into`` at the INS).  The baseline in the same run: the same verbs
written as before, with numba's matrix products and LAPACK's inverse and solve
(``F @ P @ F.T + Q`` then ``symmetrize``; K = P H^T inv(S); the NIS by ``solve``).
"""

import argparse
import time

import numpy as np
from numba import njit

from _common import emit

from insbench import earth, units as u  # noqa: E402
from insbench.estimation import errormodel, filters  # noqa: E402
from insbench.ins import strapdown  # noqa: E402
from insbench.sensors.imu_errors import ImuSpec  # noqa: E402


@njit(cache=False)
def _predict_nonzeros(x, P, F, Q):
    n = x.shape[0]
    FP = np.zeros((n, n))
    x_new = np.zeros(n)
    for i in range(n):
        for k in range(n):
            f = F[i, k]
            if f != 0.0:
                x_new[i] += f * x[k]
                for j in range(n):
                    FP[i, j] += f * P[k, j]
    x[:] = x_new
    for i in range(n):
        for j in range(i, n):
            s = Q[i, j]
            for k in range(n):
                if F[j, k] != 0.0:
                    s += FP[i, k] * F[j, k]
            P[i, j] = s
            P[j, i] = s


@njit(cache=False)
def _update_products(x, P, z, H, r):
    nu = z - H @ x
    PHT = P @ H.T
    S = H @ PHT + np.diag(r)
    K = PHT @ np.linalg.inv(S)
    x += K @ nu
    IKH = np.eye(x.shape[0]) - K @ H
    P[:, :] = IKH @ P @ IKH.T + K @ np.diag(r) @ K.T
    filters.symmetrize(P)
    return nu @ np.linalg.solve(S, nu)


@njit(cache=False)
def _update_loops(x, P, z, H, r, w):
    nu, S = filters.kf_update(x, P, z, H, r)
    filters.cholesky_solve_rows(S, nu.reshape(1, -1), w)
    return nu @ w[0]


@njit(cache=False)
def _loop_predict(fn, x, P, F, Q, calls):
    for _ in range(calls):
        fn(x, P, F, Q)


def _model():
    spec = ImuSpec.from_field_units(gyro_bias_dph=0.0011, arw_dpsh=0.0011, accel_bias_ug=30)
    layout = errormodel.StateLayout.from_spec(spec)
    lat = 36.0 * u.DEG
    ins = strapdown.initial_state(lat, 0.0, 0.0, np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0]))
    g = earth.gravity(lat, 0.0)
    dtheta = np.tile(earth.omega_ie_n(lat) * 0.01, (100, 1))
    dv = np.tile([0.0, 0.0, -g * 0.01], (100, 1))
    Phi, Qd = filters.Interval(1.0, 0.01, None, None, ins, ins, dtheta, dv, layout, spec,
                               strapdown.HOLD, 0.0).model_at()  # the model at the INS at rest
    P0 = np.diag(np.r_[[1e-8] * 3, [1e-4] * 3, [1e-12] * 3, [1e-13] * 3, [1e-8] * 3])
    H = np.zeros((3, layout.n))
    R_N, R_E = earth.radii(lat)
    H[0, errormodel.DLAT], H[1, errormodel.DLON], H[2, errormodel.DH] = R_N, R_E * np.cos(lat), -1.0
    return Phi, Qd, P0, H


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--calls", type=int, default=200_000)
    calls = ap.parse_args().calls
    Phi, Qd, P0, H = _model()
    n = P0.shape[0]
    z, r = np.array([1.0, -2.0, 0.5]), np.full(3, 2.25)
    figures = {"states": n, "phi_nonzero_fraction": float(np.mean(Phi != 0.0))}
    for name, fn in (("predict_us", filters.kf_predict), ("predict_nonzeros_us", _predict_nonzeros)):
        P = P0.copy()
        _loop_predict(fn, np.zeros(n), P, Phi, Qd, 10)
        t0 = time.perf_counter()
        _loop_predict(fn, np.zeros(n), P, Phi, Qd, calls)
        figures[name] = round((time.perf_counter() - t0) / calls * 1e6, 3)
    w = np.empty((1, 3))
    for name, step in (("update_nis_us", lambda x, P: _update_loops(x, P, z, H, r, w)),
                       ("update_nis_products_us", lambda x, P: _update_products(x, P, z, H, r))):
        step(np.zeros(n), P0.copy())
        x, P = np.zeros(n), P0.copy()
        t0 = time.perf_counter()
        for _ in range(calls // 10):  # one update per 10 predictions: Python's call included
            step(x, P)
            P[:, :] = P0
        figures[name] = round((time.perf_counter() - t0) / (calls // 10) * 1e6, 3)
    figures["predict_nonzeros_speedup"] = round(figures["predict_us"] / figures["predict_nonzeros_us"], 2)
    figures["update_speedup"] = round(figures["update_nis_products_us"] / figures["update_nis_us"], 2)
    emit(figures)


if __name__ == "__main__":
    main()
