"""Full-state nonlinear strapdown mechanization in the NED frame (compiled).

Per IMU sample k (interval dt, increments dtheta_k, dv_k) the algorithm is
Savage's two-speed formulation with the two previous samples for coning and
sculling (Savage 1998, JGCD 21(1) and 21(2); Titterton & Weston 2004, 11.2):

* attitude: q_bn <- q(-zeta) (x) q_bn (x) q(phi), with
  phi  = dtheta_k + (178 dtheta_k-1 x dtheta_k - 88 dtheta_k-2 x dtheta_k
                    + 19 dtheta_k-3 x dtheta_k + dtheta_k-2 x dtheta_k-1) / 720   (coning;
  with fewer previous samples, the lower forms of ``CONING``).  The coefficients make it
  exact for a rate cubic in time over the four samples, w0 + w1 t + w2 t^2 + w3 t^3: the
  rotation vector's cross terms (Bortz) are sum over n < m of
  w_n x w_m h^(n+m+2) (1/(n+1) - 1/(m+1)) / (2 (n+m+2)), through h^5 (h = dt), spanned by
  the four products.  The classic (1/12) dtheta_k-1 x dtheta_k is exact for linear rates
  only: a ship rolling 5 deg at 10 s on a table turning at 6 deg/s then drifted in heading
  by 3e-9 rad in 6 h at 50 Hz (its w0 x w2 and h^5 terms), 1e-2 m of position in 24 h.
  Beyond the cross products, the Bortz equation's third-order terms (1/2) int beta x omega +
  (1/12) int alpha x (alpha x omega), beta = (1/2) int alpha x omega, cancel at h^4 and leave
  h^5 [(1/360) w0 x (w0 x w2) - (1/240) w1 x (w0 x w1)], added with w0, w1, w2 from the last
  three increments; its second term is rectified on a turning table in a seaway
  (-(1/240) Omega |w1|^2 h^5 about the table axis: 1.3e-11 rad/h at 100 Hz for 5 deg of
  roll at 10 s under 6 deg/s, 2e-3 m in 24 h, if left out);
  zeta = (omega_ie_n + omega_en_n) dt at the interval midpoint: the exact
  rotation of the navigation frame (rotation vector to quaternion, not I - [zeta x]);
* velocity: v_n <- v_n + (I - [zeta x]/2) C_bn dv_b + (g_n - (2 omega_ie_n + omega_en_n) x v_n) dt,
  dv_b = dv_k + (1 - cos a)/a^2 dtheta_k x dv_k + (1 - sin a / a)/a^2 dtheta_k x (dtheta_k x dv_k)
         + the sculling terms: each coning product dtheta_i x dtheta_j above, with its
           coefficient, as dtheta_i x dv_j + dv_i x dtheta_j,   a = |dtheta_k|
  (Savage's exact rotation compensation, coefficients 1/2 - a^2/24 + a^4/720 and
  1/6 - a^2/120 + a^4/5040 from their series, and the sculling terms with the coning's
  coefficients, Ignagni's equivalence), with the Coriolis
  and transport terms at the midpoint velocity extrapolated from the last two samples.
  The rotation's higher terms matter on a turntable: with only (1/2) dtheta x dv, an IMU
  slewing at 10 deg/s sees a false horizontal specific force of 2e-9 m/s^2 at 100 Hz (the
  dropped terms are O(a^2 dv) and O(a^3 dv) per sample, tests/truth/test_turntable.py);
* position: trapezoidal integration of lat_dot = v_N/(R_N+h), lon_dot = v_E/((R_E+h) cos lat),
  summed with compensation (Kahan): a step's dlat is ~1e-16 of lat on a slow ship, so plain
  sums round every step the same way (a velocity error of 3e-8 m/s moved the position by
  nothing for hours and then by one ulp, 7e-10 m, every sample: 1e-3 m in 24 h at rest).
* vertical channel: ``VERT_HOLD`` (default, marine: h held at the reference
  height and v_D = 0), ``VERT_DAMPED`` (second-order loop to the reference
  height, critically damped with time constant tau: k1 = 2/tau, k2 = 1/tau^2),
  or ``VERT_FREE`` (pure inertial, unstable with time constant sqrt(R/2g) ~ 9.5 min).

Every run's state is a flat float64 vector (layout below).  The kernel is
chunk-invariant: running N samples in one call or in several calls gives
bit-identical results, because everything carried between samples lives in
the state vector and epochs are counted from the run's start.
"""

from dataclasses import dataclass

import numpy as np
from numba import njit

from insbench import earth
from insbench.attitude import apply_attitude_correction
from insbench.earth import OMEGA_IE

# state layout: every slot named once (the compiled kernels read these module-level integers
# as constants); a 3-vector is named by its first slot, its slice beside it
Q0 = 0  #: q_bn (scalar first) in Q0..Q0+3
VN, VE, VD = 4, 5, 6  #: v_n [m/s]
LAT, LON, HGT = 7, 8, 9  #: geodetic position [rad, rad, m]
DTH_P0 = 10  #: previous dtheta (coning/sculling memory), 3 slots
DV_P0 = 13  #: previous dv, 3 slots
V_P0 = 16  #: previous velocity (midpoint extrapolation), 3 slots
HAS_PREV = 19  #: previous samples in the memory: 0 to 3 (3: three or more)
K_SAMPLE = 20  #: samples integrated since the start of the run (float)
SIN_LAT, COS_LAT = 21, 22  #: sin, cos of LAT, carried incrementally (resynchronised)
RN_P, RE_P, G_P = 23, 24, 25  #: radii and gravity at the previous step's midpoint
LAT_LO, LON_LO = 26, 27  #: the compensated sums' low parts of LAT and LON [rad]
DTH_PP0 = 28  #: the dtheta two samples back (coning/sculling memory), 3 slots
DV_PP0 = 31  #: the dv two samples back, 3 slots
DTH_PPP0, DV_PPP0 = 34, 37  #: the third dtheta and dv back, 3 slots each
Q_LO0 = 40  #: the compensated sum's low part of q_bn, 4 slots
N_STATE = 44
Q, V = slice(Q0, Q0 + 4), slice(VN, VD + 1)
V_P = slice(V_P0, V_P0 + 3)

#: sin/cos(lat) are updated by the angle-sum formula each sample and recomputed
#: exactly every RESYNC samples (counted from the run start, so chunk-invariant)
RESYNC = 65536

# output (navigation record) layout
OUT_COLUMNS = ("t", "lat", "lon", "h", "v_N", "v_E", "v_D", "q0", "q1", "q2", "q3")
O_T, O_LAT, O_LON, O_H, O_VN, O_VE, O_VD, O_Q0 = 0, 1, 2, 3, 4, 5, 6, 7  #: q in O_Q0..O_Q0+3
N_OUT = len(OUT_COLUMNS)
O_Q = slice(O_Q0, O_Q0 + 4)

VERT_HOLD, VERT_DAMPED, VERT_FREE = 0, 1, 2
VERTICAL_MODES = {"hold": VERT_HOLD, "damped": VERT_DAMPED, "free": VERT_FREE}


@dataclass(frozen=True)
class VerticalChannel:
    """The vertical-channel choice, one value threaded everywhere (integrator, error model,
    covariance, filter): ``mode`` one of VERT_HOLD, VERT_DAMPED, VERT_FREE (see the module
    docstring) and ``tau_s`` [s], the damped loop's time constant (unused otherwise)."""
    mode: int = VERT_HOLD
    tau_s: float = 100.0

    def __post_init__(self):
        if self.mode not in VERTICAL_MODES.values():
            raise ValueError(f"unknown vertical channel mode {self.mode}")
        if not self.tau_s > 0:
            raise ValueError(f"vertical channel: tau_s must be > 0, got {self.tau_s}")

    @classmethod
    def named(cls, name, tau_s=100.0):
        """From the scenario's name of the mode: "hold", "damped" or "free"."""
        return cls(VERTICAL_MODES[name], float(tau_s))

    def kernel_args(self, h_ref):
        """(mode, h_ref, tau) as ``integrate`` takes them; h_ref [m] the reference height."""
        return self.mode, float(h_ref), float(self.tau_s)


#: the default: marine, height held at the reference
HOLD = VerticalChannel()


def initial_state(lat, lon, h, v_n, q_bn):
    """A state vector at rest in the algorithm's memory (no previous sample)."""
    x = np.zeros(N_STATE)
    x[Q] = np.asarray(q_bn, dtype=float) / np.linalg.norm(q_bn)
    x[V] = v_n
    x[LAT], x[LON], x[HGT] = lat, lon, h
    x[V_P] = v_n
    x[SIN_LAT], x[COS_LAT] = np.sin(lat), np.cos(lat)
    x[RN_P], x[RE_P] = earth.radii(lat)
    x[G_P] = earth.gravity(lat, h)
    return x


def correct(x, dphi=None, dv=None, dpos=None):
    """Apply error-state corrections (estimated errors are *subtracted*) to state(s) x in place.

    dphi: phi-angle attitude error [rad] (C_computed = (I - [phi x]) C_true);
    dv: velocity error [m/s]; dpos: (dlat, dlon, dh) [rad, rad, m].  Works on
    a single state (N_STATE,) or a batch (runs, N_STATE).  The coning/sculling
    memory is kept; the velocity memory is shifted by the same correction so
    the midpoint extrapolation stays consistent.
    """
    if dphi is not None:
        x[..., Q] = apply_attitude_correction(x[..., Q], dphi)
        x[..., Q_LO0:Q_LO0 + 4] = 0.0
    if dv is not None:
        x[..., V] -= dv
        x[..., V_P] -= dv
    if dpos is not None:
        dpos = np.asarray(dpos, dtype=float)
        x[..., LAT] -= dpos[..., 0]
        x[..., LON] -= dpos[..., 1]
        x[..., HGT] -= dpos[..., 2]
        x[..., SIN_LAT] = np.sin(x[..., LAT])
        x[..., COS_LAT] = np.cos(x[..., LAT])


@njit(cache=True, nogil=True)
def correct_state(x, dphi, dv, dpos):
    """Compiled twin of :func:`correct` for one state: dphi, dv, dpos (3,) are subtracted."""
    b0, b1, b2, b3 = _rotvec_quat(dphi[0], dphi[1], dphi[2])
    q0, q1, q2, q3 = x[Q0], x[Q0 + 1], x[Q0 + 2], x[Q0 + 3]
    r0 = b0 * q0 - b1 * q1 - b2 * q2 - b3 * q3
    r1 = b0 * q1 + b1 * q0 + b2 * q3 - b3 * q2
    r2 = b0 * q2 - b1 * q3 + b2 * q0 + b3 * q1
    r3 = b0 * q3 + b1 * q2 - b2 * q1 + b3 * q0
    nq = np.sqrt(r0 * r0 + r1 * r1 + r2 * r2 + r3 * r3)
    x[Q0], x[Q0 + 1], x[Q0 + 2], x[Q0 + 3] = r0 / nq, r1 / nq, r2 / nq, r3 / nq
    x[Q_LO0:Q_LO0 + 4] = 0.0
    for i in range(3):
        x[VN + i] -= dv[i]
        x[V_P0 + i] -= dv[i]
        x[LAT + i] -= dpos[i]  # LAT, LON, HGT are consecutive
    x[SIN_LAT], x[COS_LAT] = np.sin(x[LAT]), np.cos(x[LAT])


@njit(cache=True, inline="always")
def _kahan(total, low, step):
    """(total + step, the new low part): Kahan's compensated sum, ``low`` carrying what the
    rounding of each addition lost (subtracted from the next step)."""
    y = step - low
    t = total + y
    return t, (t - total) - y


@njit(cache=True, inline="always")
def _rotvec_dquat(x, y, z):
    """The quaternion of a rotation vector less the identity, (w - 1, x, y, z) (w - 1 from its
    own series, not by cancellation): short series below 1e-2 rad (error < 1e-17)."""
    a2 = x * x + y * y + z * z
    if a2 < 1e-4:
        w1 = a2 * (a2 * (1.0 / 384.0) - 1.0 / 8.0)
        k = 0.5 - a2 * (1.0 / 48.0) + a2 * a2 * (1.0 / 3840.0)
    else:
        a = np.sqrt(a2)
        w1 = -2.0 * np.sin(0.25 * a) ** 2
        k = np.sin(0.5 * a) / a
    return w1, k * x, k * y, k * z


@njit(cache=True, inline="always")
def _rotvec_quat(x, y, z):
    """Quaternion of a rotation vector (``_rotvec_dquat`` plus the identity)."""
    w1, qx, qy, qz = _rotvec_dquat(x, y, z)
    return 1.0 + w1, qx, qy, qz


#: coning (and, by Ignagni's equivalence, sculling) coefficients by the number of previous
#: samples (0, 1, 2, 3): those of the products dtheta_k-1 x dtheta_k, dtheta_k-2 x dtheta_k,
#: dtheta_k-3 x dtheta_k and dtheta_k-2 x dtheta_k-1, exact for a rate polynomial in time of
#: degree 1, 2 and 3 over the samples (the module docstring)
CONING = np.array([[0.0, 0.0, 0.0, 0.0],
                   [1.0 / 12.0, 0.0, 0.0, 0.0],
                   [121.0 / 720.0, -31.0 / 720.0, 0.0, 1.0 / 720.0],
                   [178.0 / 720.0, -88.0 / 720.0, 19.0 / 720.0, 1.0 / 720.0]])


@njit(cache=True, nogil=True, fastmath={"contract"})
def integrate(x, dtheta, dv, dt, out_every, out, vert_mode=VERT_HOLD, h_ref=0.0, tau_v=100.0):
    """Integrate n samples of increments (n, 3) into state x (updated in place).

    Writes a record (``OUT_COLUMNS``) into ``out`` at the end of every sample
    whose run-global index + 1 is a multiple of ``out_every``; returns the
    number of records written.  Compiled with ``fastmath={"contract"}``:
    multiply-adds fuse (one rounding instead of two); nothing is reassociated.
    """
    q0, q1, q2, q3 = x[Q0], x[Q0 + 1], x[Q0 + 2], x[Q0 + 3]
    vN, vE, vD = x[VN], x[VE], x[VD]
    lat, lon, h = x[LAT], x[LON], x[HGT]
    lat_lo, lon_lo = x[LAT_LO], x[LON_LO]
    ql0, ql1, ql2, ql3 = x[Q_LO0], x[Q_LO0 + 1], x[Q_LO0 + 2], x[Q_LO0 + 3]
    ap0, ap1, ap2 = x[DTH_P0], x[DTH_P0 + 1], x[DTH_P0 + 2]
    up0, up1, up2 = x[DV_P0], x[DV_P0 + 1], x[DV_P0 + 2]
    vpN, vpE, vpD = x[V_P0], x[V_P0 + 1], x[V_P0 + 2]
    bp0, bp1, bp2 = x[DTH_PP0], x[DTH_PP0 + 1], x[DTH_PP0 + 2]
    vp0, vp1, vp2 = x[DV_PP0], x[DV_PP0 + 1], x[DV_PP0 + 2]
    cp0, cp1, cp2 = x[DTH_PPP0], x[DTH_PPP0 + 1], x[DTH_PPP0 + 2]
    xp0, xp1, xp2 = x[DV_PPP0], x[DV_PPP0 + 1], x[DV_PPP0 + 2]
    n_prev = int(x[HAS_PREV])
    ks = int(x[K_SAMPLE])
    slat, clat = x[SIN_LAT], x[COS_LAT]
    RN_p, RE_p, g_p = x[RN_P], x[RE_P], x[G_P]
    k1 = 2.0 / tau_v
    k2 = 1.0 / (tau_v * tau_v)
    c6, c24, c120, c720, c5040 = 1.0 / 6.0, 1.0 / 24.0, 1.0 / 120.0, 1.0 / 720.0, 1.0 / 5040.0
    c240 = 1.0 / 240.0
    io = 0
    for k in range(dtheta.shape[0]):
        a0, a1, a2 = dtheta[k, 0], dtheta[k, 1], dtheta[k, 2]
        u0, u1, u2 = dv[k, 0], dv[k, 1], dv[k, 2]
        # coning, rotation and sculling (previous-sample algorithm)
        p0 = a0
        p1 = a1
        p2 = a2
        r0 = a1 * u2 - a2 * u1  # dtheta x dv
        r1 = a2 * u0 - a0 * u2
        r2 = a0 * u1 - a1 * u0
        s2 = a0 * a0 + a1 * a1 + a2 * a2  # |dtheta|^2: the rotation's coefficients
        k1r = 0.5 - s2 * (c24 - s2 * c720)  # (1 - cos a) / a^2
        k2r = c6 - s2 * (c120 - s2 * c5040)  # (1 - sin a / a) / a^2
        w0 = u0 + k1r * r0 + k2r * (a1 * r2 - a2 * r1)
        w1 = u1 + k1r * r1 + k2r * (a2 * r0 - a0 * r2)
        w2 = u2 + k1r * r2 + k2r * (a0 * r1 - a1 * r0)
        # coning and sculling (CONING's row by how many previous samples there are; the
        # memories start at zero): phi += H_theta x dtheta_k + k21 dtheta_k-2 x dtheta_k-1 and
        # dv_b += H_theta x dv_k + H_v x dtheta_k + k21 (dtheta_k-2 x dv_k-1 + dv_k-2 x dtheta_k-1),
        # H = k10 (k-1) + k20 (k-2) + k30 (k-3) of the remembered increments
        k10, k20, k30, k21 = CONING[n_prev]
        h0 = k10 * ap0 + k20 * bp0 + k30 * cp0
        h1 = k10 * ap1 + k20 * bp1 + k30 * cp1
        h2 = k10 * ap2 + k20 * bp2 + k30 * cp2
        g0 = k10 * up0 + k20 * vp0 + k30 * xp0
        g1 = k10 * up1 + k20 * vp1 + k30 * xp1
        g2 = k10 * up2 + k20 * vp2 + k30 * xp2
        p0 += h1 * a2 - h2 * a1 + k21 * (bp1 * ap2 - bp2 * ap1)
        p1 += h2 * a0 - h0 * a2 + k21 * (bp2 * ap0 - bp0 * ap2)
        p2 += h0 * a1 - h1 * a0 + k21 * (bp0 * ap1 - bp1 * ap0)
        w0 += (h1 * u2 - h2 * u1 + g1 * a2 - g2 * a1
               + k21 * (bp1 * up2 - bp2 * up1 + vp1 * ap2 - vp2 * ap1))
        w1 += (h2 * u0 - h0 * u2 + g2 * a0 - g0 * a2
               + k21 * (bp2 * up0 - bp0 * up2 + vp2 * ap0 - vp0 * ap2))
        w2 += (h0 * u1 - h1 * u0 + g0 * a1 - g1 * a0
               + k21 * (bp0 * up1 - bp1 * up0 + vp0 * ap1 - vp1 * ap0))
        if n_prev > 1:
            # the rotation vector's third-order (triple-product) terms, h^5 [(1/360) w0 x (w0 x w2)
            # - (1/240) w1 x (w0 x w1)], with w0 h = dtheta_k, w1 h^2 = d1 = dtheta_k - dtheta_k-1,
            # w2 h^3 = d2 / 2, d2 = d1 - (dtheta_k-1 - dtheta_k-2)
            d10, d11, d12 = a0 - ap0, a1 - ap1, a2 - ap2
            d20, d21, d22 = d10 - (ap0 - bp0), d11 - (ap1 - bp1), d12 - (ap2 - bp2)
            x0, x1, x2 = a1 * d22 - a2 * d21, a2 * d20 - a0 * d22, a0 * d21 - a1 * d20  # w0 x d2
            y0, y1, y2 = a1 * d12 - a2 * d11, a2 * d10 - a0 * d12, a0 * d11 - a1 * d10  # w0 x d1
            p0 += c720 * (a1 * x2 - a2 * x1) - c240 * (d11 * y2 - d12 * y1)
            p1 += c720 * (a2 * x0 - a0 * x2) - c240 * (d12 * y0 - d10 * y2)
            p2 += c720 * (a0 * x1 - a1 * x0) - c240 * (d10 * y1 - d11 * y0)
        if n_prev:
            mN = 1.5 * vN - 0.5 * vpN
            mE = 1.5 * vE - 0.5 * vpE
            mD = 1.5 * vD - 0.5 * vpD
        else:
            mN, mE, mD = vN, vE, vD
        # navigation-frame quantities at the midpoint (latitude extrapolated);
        # sin/cos by the angle-sum formula, second order in the tiny step
        if ks % RESYNC == 0:
            slat = np.sin(lat)
            clat = np.cos(lat)
        dm = 0.5 * dt * mN / (RN_p + h)
        e = 1.0 - 0.5 * dm * dm
        sl = slat * e + clat * dm
        cl = clat * e - slat * dm
        # radii and gravity of the previous midpoint: off the latitude dependency
        # chain (relative lag error ~ dR/dlat dlat / R < 1e-10 per step)
        iRN = 1.0 / (RN_p + h)
        iRE = 1.0 / (RE_p + h)
        g = g_p
        RN_p, RE_p, g_p = earth.radii_gravity(sl, h)
        icl = 1.0 / cl
        wieN = OMEGA_IE * cl
        wieD = -OMEGA_IE * sl
        wenN = mE * iRE
        wenE = -mN * iRN
        wenD = -mE * sl * icl * iRE
        z0 = (wieN + wenN) * dt
        z1 = wenE * dt
        z2 = (wieD + wenD) * dt
        # velocity: C_bn(k-1) dv_b, nav-frame rotation, gravity and Coriolis
        c00 = 1.0 - 2.0 * (q2 * q2 + q3 * q3)
        c01 = 2.0 * (q1 * q2 - q0 * q3)
        c02 = 2.0 * (q1 * q3 + q0 * q2)
        c10 = 2.0 * (q1 * q2 + q0 * q3)
        c11 = 1.0 - 2.0 * (q1 * q1 + q3 * q3)
        c12_ = 2.0 * (q2 * q3 - q0 * q1)
        c20 = 2.0 * (q1 * q3 - q0 * q2)
        c21 = 2.0 * (q2 * q3 + q0 * q1)
        c22 = 1.0 - 2.0 * (q1 * q1 + q2 * q2)
        fN = c00 * w0 + c01 * w1 + c02 * w2
        fE = c10 * w0 + c11 * w1 + c12_ * w2
        fD = c20 * w0 + c21 * w1 + c22 * w2
        fN2 = fN - 0.5 * (z1 * fD - z2 * fE)
        fE2 = fE - 0.5 * (z2 * fN - z0 * fD)
        fD2 = fD - 0.5 * (z0 * fE - z1 * fN)
        cx = 2.0 * wieN + wenN
        cy = wenE
        cz = 2.0 * wieD + wenD
        nN = vN + fN2 - (cy * mD - cz * mE) * dt
        nE = vE + fE2 - (cz * mN - cx * mD) * dt
        nD = vD + fD2 + (g - (cx * mE - cy * mN)) * dt
        # vertical channel
        if vert_mode == VERT_HOLD:
            nD = 0.0
            h_new = h_ref
        elif vert_mode == VERT_DAMPED:
            dh = h - h_ref
            nD += k2 * dh * dt
            h_new = h - (0.5 * (vD + nD) + k1 * dh) * dt
        else:
            h_new = h - 0.5 * (vD + nD) * dt
        # position (trapezoidal)
        dlat = 0.5 * (vN + nN) * dt * iRN
        lat_new, lat_lo = _kahan(lat, lat_lo, dlat)  # compensated sums
        lon, lon_lo = _kahan(lon, lon_lo, 0.5 * (vE + nE) * dt * iRE * icl)
        e = 1.0 - 0.5 * dlat * dlat
        slat, clat = slat * e + clat * dlat, clat * e - slat * dlat
        # attitude: q <- q(-zeta) q q(phi), as q + dq with q(phi) = 1 + b, q(-zeta) = 1 + e:
        # dq = q b + e (q + q b) (small terms only), renormalised to first order by the norm
        # at the start (the rotations keep it: exact to 1e-32 while |q| = 1 +- 1e-16; off the
        # dependency chain of q) and summed with compensation (Kahan) like the
        # position: at rest q b and e q nearly cancel and q + dq would round the same way
        # every sample (a heading drift of 4e-10 rad a day)
        b0, b1, b2, b3 = _rotvec_dquat(p0, p1, p2)
        e0, e1, e2, e3 = _rotvec_dquat(-z0, -z1, -z2)
        nq = 0.5 * (1.0 - (q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3))  # |q| - 1 at the start
        r0 = q0 * b0 - q1 * b1 - q2 * b2 - q3 * b3
        r1 = q0 * b1 + q1 * b0 + q2 * b3 - q3 * b2
        r2 = q0 * b2 - q1 * b3 + q2 * b0 + q3 * b1
        r3 = q0 * b3 + q1 * b2 - q2 * b1 + q3 * b0
        t0, t1, t2, t3 = q0 + r0, q1 + r1, q2 + r2, q3 + r3
        d0 = r0 + e0 * t0 - e1 * t1 - e2 * t2 - e3 * t3
        d1 = r1 + e0 * t1 + e1 * t0 + e2 * t3 - e3 * t2
        d2 = r2 + e0 * t2 - e1 * t3 + e2 * t0 + e3 * t1
        d3 = r3 + e0 * t3 + e1 * t2 - e2 * t1 + e3 * t0
        q0, ql0 = _kahan(q0, ql0, d0 + q0 * nq)
        q1, ql1 = _kahan(q1, ql1, d1 + q1 * nq)
        q2, ql2 = _kahan(q2, ql2, d2 + q2 * nq)
        q3, ql3 = _kahan(q3, ql3, d3 + q3 * nq)
        # shift memories
        vpN, vpE, vpD = vN, vE, vD
        vN, vE, vD = nN, nE, nD
        lat = lat_new
        h = h_new
        cp0, cp1, cp2 = bp0, bp1, bp2
        xp0, xp1, xp2 = vp0, vp1, vp2
        bp0, bp1, bp2 = ap0, ap1, ap2
        vp0, vp1, vp2 = up0, up1, up2
        ap0, ap1, ap2 = a0, a1, a2
        up0, up1, up2 = u0, u1, u2
        n_prev = min(n_prev + 1, 3)
        ks += 1
        if ks % out_every == 0:
            out[io, O_T] = ks * dt
            out[io, O_LAT] = lat
            out[io, O_LON] = lon
            out[io, O_H] = h
            out[io, O_VN] = vN
            out[io, O_VE] = vE
            out[io, O_VD] = vD
            out[io, O_Q0] = q0
            out[io, O_Q0 + 1] = q1
            out[io, O_Q0 + 2] = q2
            out[io, O_Q0 + 3] = q3
            io += 1
    x[Q0], x[Q0 + 1], x[Q0 + 2], x[Q0 + 3] = q0, q1, q2, q3
    x[VN], x[VE], x[VD] = vN, vE, vD
    x[LAT], x[LON], x[HGT] = lat, lon, h
    x[LAT_LO], x[LON_LO] = lat_lo, lon_lo
    x[Q_LO0], x[Q_LO0 + 1], x[Q_LO0 + 2], x[Q_LO0 + 3] = ql0, ql1, ql2, ql3
    x[DTH_P0], x[DTH_P0 + 1], x[DTH_P0 + 2] = ap0, ap1, ap2
    x[DV_P0], x[DV_P0 + 1], x[DV_P0 + 2] = up0, up1, up2
    x[V_P0], x[V_P0 + 1], x[V_P0 + 2] = vpN, vpE, vpD
    x[DTH_PP0], x[DTH_PP0 + 1], x[DTH_PP0 + 2] = bp0, bp1, bp2
    x[DV_PP0], x[DV_PP0 + 1], x[DV_PP0 + 2] = vp0, vp1, vp2
    x[DTH_PPP0], x[DTH_PPP0 + 1], x[DTH_PPP0 + 2] = cp0, cp1, cp2
    x[DV_PPP0], x[DV_PPP0 + 1], x[DV_PPP0 + 2] = xp0, xp1, xp2
    x[HAS_PREV] = n_prev
    x[K_SAMPLE] = ks
    x[SIN_LAT], x[COS_LAT] = slat, clat
    x[RN_P], x[RE_P], x[G_P] = RN_p, RE_p, g_p
    return io


@njit(cache=True, nogil=True)
def integrate_many(X, dtheta, dv, dt, bias, vert_mode=VERT_HOLD, h_ref=0.0, tau_v=100.0):
    """Integrate the same increments (n, 3) into each state of X (k, N_STATE) in place, each
    with its own sensor offsets removed first: bias (k, 2, 3) [rad/s, m/s^2] (gyro, accel),
    subtracted times dt from every sample (a filter's sigma points or hypotheses, each with
    its bias).  No records are written."""
    n = dtheta.shape[0]
    mt = np.empty((n, 3))
    mv = np.empty((n, 3))
    none = np.empty((0, N_OUT))
    # no sample index reaches it: no record (computed, not a constant: numba would compile
    # ``integrate`` once more for the literal)
    big = (1 << 62) + 0 * n
    for r in range(X.shape[0]):
        for k in range(n):
            for i in range(3):
                mt[k, i] = dtheta[k, i] - bias[r, 0, i] * dt
                mv[k, i] = dv[k, i] - bias[r, 1, i] * dt
        integrate(X[r], mt, mv, dt, big, none, vert_mode, h_ref, tau_v)


def n_records(ks, n, out_every):
    """Number of records ``integrate`` writes for n samples starting at run sample ks."""
    return (ks + n) // out_every - ks // out_every
