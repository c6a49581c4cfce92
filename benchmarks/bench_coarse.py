"""The inertial-frame coarse alignment per run (``ins.coarse.coarse_inertial``) against the
per-block loop it replaced, in one run, on the same window; and that both give the same C_bn.

    python benchmarks/bench_coarse.py [--window-s 300] [--rate-hz 100] [--block-s 0.5]

The case: a ship at 10 kn at 36 deg with a noisy reference velocity (0.01 m/s) at the end of
every block, the IMU's increments of a level, slowly yawing body.  Every Monte-Carlo run of
an underway alignment (``alignment.method: inertial``) calls it once.  The baseline: the
reference's integral and the navigation frame's rotation summed block by block in Python
(one Earth-rate, transport-rate, quaternion and DCM call per block), as before.
"""

import argparse

import numpy as np

from _common import emit, timed

from insbench import earth  # noqa: E402
from insbench.attitude import quat_mult, quat_to_dcm, rotvec_to_quat  # noqa: E402
from insbench.ins import coarse  # noqa: E402


def per_block_loop(dtheta, dv, dt, lat, h, v_n, block):
    """The baseline: ``coarse_inertial`` with beta summed in a Python loop over the blocks."""
    alpha, q_b0_b = coarse._alpha(np.ascontiguousarray(dtheta), np.ascontiguousarray(dv), block)
    T = block * dt
    q_n0_n = np.array([1.0, 0.0, 0.0, 0.0])
    beta = np.zeros((alpha.shape[0], 3))
    integral, C_prev = np.zeros(3), np.eye(3)
    g = earth.gravity(lat, h)
    for k in range(alpha.shape[0]):
        w_in = (earth.omega_ie_n(0.5 * (lat[k] + lat[k + 1]))
                + earth.omega_en_n(0.5 * (lat[k] + lat[k + 1]), h[k], 0.5 * (v_n[k] + v_n[k + 1])))
        q_n0_n = quat_mult(q_n0_n, rotvec_to_quat(w_in * T))
        C = quat_to_dcm(q_n0_n)
        term = [np.cross(earth.omega_ie_n(lat[i]), v_n[i]) - np.array([0.0, 0.0, g[i]]) for i in (k, k + 1)]
        integral += 0.5 * T * (C_prev @ term[0] + C @ term[1])
        beta[k] = C @ v_n[k + 1] - v_n[0] + integral
        C_prev = C
    U, _, Vt = np.linalg.svd(beta.T @ alpha)
    C_b0n0 = U @ np.diag([1.0, 1.0, np.linalg.det(U @ Vt)]) @ Vt
    return C.T @ C_b0n0 @ quat_to_dcm(q_b0_b)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--window-s", type=float, default=300.0)
    ap.add_argument("--rate-hz", type=float, default=100.0)
    ap.add_argument("--block-s", type=float, default=0.5)
    args = ap.parse_args()
    dt = 1.0 / args.rate_hz
    block = int(round(args.block_s / dt))
    n = int(round(args.window_s / dt)) // block * block
    m = n // block
    rng = np.random.default_rng(7)
    lat = np.radians(36.0) + 5.14 / earth.A * dt * block * np.arange(m + 1)
    h = np.zeros(m + 1)
    v_n = np.tile([5.14, 0.0, 0.0], (m + 1, 1)) + 0.01 * rng.standard_normal((m + 1, 3))
    dtheta = np.tile([0.0, 0.0, 1e-5 * dt], (n, 1)) + 1e-7 * rng.standard_normal((n, 3))
    dv = np.tile([0.0, 0.0, -9.8 * dt], (n, 1)) + 1e-5 * rng.standard_normal((n, 3))
    call = (dtheta, dv, dt, lat, h, v_n, block)
    coarse.coarse_inertial(*call)  # compiled (or loaded) before timing
    best = {}
    for name, f in (("vectorised", coarse.coarse_inertial), ("per-block loop", per_block_loop)):
        C, best[name] = min((timed(f, *call) for _ in range(5)), key=lambda r: r[1])
        print(f"{name:15s}: {best[name] * 1e3:7.2f} ms per run ({m} blocks)")
        if name == "vectorised":
            C_new = C
    diff = float(np.abs(C_new - C).max())
    print(f"speed-up {best['per-block loop'] / best['vectorised']:.0f}x; largest difference of "
          f"the two C_bn {diff:.1e}")
    emit({"blocks": m, "vectorised_ms": round(best["vectorised"] * 1e3, 3),
          "per_block_loop_ms": round(best["per-block loop"] * 1e3, 3), "max_abs_difference": diff})


if __name__ == "__main__":
    main()
