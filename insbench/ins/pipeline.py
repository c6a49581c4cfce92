"""Streaming truth -> IMU errors -> strapdown pipeline for a batch of runs.

Thin orchestration over the compiled kernels: the true increments of a chunk
are generated once and shared by every run; each run corrupts them with its
own errors and generator and integrates them, on a pool of threads (the
kernels release the GIL).  The next truth chunk is generated while the runs
integrate the current one.  Memory is bounded by the chunk size and by what
the consumer keeps of the records, not by the duration.
"""

from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
import os
import threading

import numpy as np

from insbench import attitude, earth
from insbench.ins import strapdown
from insbench.sensors import imu_errors
from insbench.timing import whole
from insbench.truth import trajectory as truth_cols, turntable
from insbench.truth.ideal_imu import TruthStream
from insbench.truth.trajectory import Trajectory


@dataclass
class Chunk:
    """Records of one chunk: truth (m, 10) and navigation records (runs, m, 11) at the same epochs."""
    truth: np.ndarray
    nav: np.ndarray


def default_workers():
    return os.cpu_count() or 1


class Batch:
    """A batch of runs on one trajectory: the integrator states and the error states."""

    def __init__(self, trajectory: Trajectory, errors: imu_errors.ImuErrors, rngs, dt,
                 out_every=1, vertical=strapdown.HOLD, initial=None, table=None, gravity=None):
        self.trajectory = trajectory
        #: the gravity field each run sees (``truth.gravity.AlongTrack``) or None: its
        #: increments join each run's true ones (``true_dv``)
        self.gravity = gravity
        #: the IMU's turntable (``truth.turntable.Schedule``) or None: the truth's increments
        #: are the IMU's, and the strapdown's attitude is the IMU's (``nav_errors``)
        self.table = table
        self.errors = errors
        self.rngs = list(rngs)
        self.dt = float(dt)
        self.out_every = int(out_every)
        self.vertical = vertical
        self.vert = vertical.kernel_args(trajectory.h0)  # as the compiled kernels take it
        if len(self.rngs) != errors.runs:
            raise ValueError(f"{len(self.rngs)} generators for {errors.runs} runs")
        if len({id(g) for g in self.rngs}) != len(self.rngs):
            raise ValueError("each run needs its own Generator (runs are integrated concurrently)")
        t0 = trajectory.at([0.0])[0]
        q0 = attitude.euler_to_quat(t0[truth_cols.YAW], t0[truth_cols.PITCH], t0[truth_cols.ROLL])
        x0 = strapdown.initial_state(t0[truth_cols.LAT], t0[truth_cols.LON], t0[truth_cols.H], t0[truth_cols.VEL], q0)
        self.x = np.tile(x0, (errors.runs, 1)) if initial is None else np.array(initial, dtype=float)
        self.err_state = np.stack([imu_errors.initial_state(errors, r) for r in range(errors.runs)])
        self.kernel_args = [imu_errors.kernel_args(errors, r, self.dt) for r in range(errors.runs)]
        self._perfect = errors.is_perfect
        self._local = threading.local()
        #: sensor-bias compensation per run, [gyro, accel] (runs, 2, 3) [rad/s, m/s^2],
        #: subtracted from the measured increments (an aligned INS's bias feedback)
        self.compensation = np.zeros((errors.runs, 2, 3))

    @property
    def runs(self):
        return self.errors.runs

    def _buffers(self, n):
        b = getattr(self._local, "buf", None)
        if b is None or b[0].shape[0] < n:
            b = (np.empty((n, 3)), np.empty((n, 3)))
            self._local.buf = b
        return b[0][:n], b[1][:n]

    def true_dv(self, r, dv, k0, frames):
        """Run r's true velocity increments of samples k0 .. (dv (n, 3), the ones every run
        shares): with a gravity field, plus its increments, -C^T delta_g dt at the IMU's
        attitudes ``frames`` (n, 3, 3) (``TruthStream.next_with_frames``); else dv itself."""
        if self.gravity is None:
            return dv
        return dv + self.gravity.increments(r, k0, self.dt, frames)

    def corrupt(self, r, dtheta, dv):
        """Run r's corrupted increments (n, 3) of true ones, new arrays, *not* compensated (a
        loop that compensates block by block, ``compensate``, corrupts a chunk at once: the
        same numbers as ``measure`` block by block, the run's noise drawn in sample order)."""
        if self._perfect:
            return dtheta, dv
        mt, mv = np.empty_like(dtheta), np.empty_like(dv)
        imu_errors.corrupt_chunk(dtheta, dv, self.dt, *self.kernel_args[r], self.err_state[r],
                                self.rngs[r], mt, mv)
        return mt, mv

    def compensate(self, r, mt, mv):
        """The corrupted increments less run r's bias compensation times dt (copies; the
        same arrays where there is none)."""
        if not self.compensation[r].any():
            return mt, mv
        return mt - self.compensation[r, 0] * self.dt, mv - self.compensation[r, 1] * self.dt

    def measure(self, r, dtheta, dv):
        """Measured (corrupted, compensated) increments of run r for true increments (views of
        per-thread buffers, valid until the thread's next call)."""
        compensated = self.compensation[r].any()
        if self._perfect and not compensated:
            return dtheta, dv
        mt, mv = self._buffers(dtheta.shape[0])
        imu_errors.corrupt_chunk(dtheta, dv, self.dt, *self.kernel_args[r], self.err_state[r],
                                self.rngs[r], mt, mv)
        if compensated:
            mt -= self.compensation[r, 0] * self.dt
            mv -= self.compensation[r, 1] * self.dt
        return mt, mv

    def step_run(self, r, dtheta, dv, out, k0=0, frames=None):
        """Corrupt and integrate one chunk of true increments for run r (samples k0 ..,
        the IMU's attitudes ``frames`` for a gravity field: ``true_dv``)."""
        mt, mv = self.measure(r, dtheta, self.true_dv(r, dv, k0, frames))
        strapdown.integrate(self.x[r], mt, mv, self.dt, self.out_every, out, *self.vert)


def stream(batch: Batch, duration, chunk_s=600.0, workers=None, truth_stream=None):
    """Yield a :class:`Chunk` per chunk of IMU samples until ``duration`` [s] is integrated.

    ``truth_stream`` continues a :class:`TruthStream` already advanced (for example
    past an alignment); by default a new one starts at t = 0.
    """
    dt = batch.dt
    n_total = whole(duration, dt, "duration", f"IMU samples of {dt:g} s", zero=True)
    if truth_stream is not None and truth_stream.dt != dt:
        raise ValueError(f"the truth stream's interval {truth_stream.dt:g} s is not the batch's "
                         f"{dt:g} s")
    n_chunk = max(1, int(round(chunk_s / dt)))
    if truth_stream is None:
        truth_stream = TruthStream(batch.trajectory, dt, batch.out_every, table=batch.table,
                                   frames=batch.gravity is not None)
    k_start = truth_stream.k
    workers = workers or default_workers()
    with ThreadPoolExecutor(max_workers=max(1, workers)) as pool:
        k = 0
        pending = pool.submit(truth_stream.next_with_frames, min(n_chunk, n_total)) if n_total else None
        while k < n_total:
            n = min(n_chunk, n_total - k)
            dtheta, dv, truth, frames = pending.result()
            if k + n < n_total:
                pending = pool.submit(truth_stream.next_with_frames, min(n_chunk, n_total - k - n))
            m = strapdown.n_records(k_start + k, n, batch.out_every)
            nav = np.empty((batch.runs, m, strapdown.N_OUT))
            list(pool.map(lambda r: batch.step_run(r, dtheta, dv, nav[r], k_start + k, frames),
                          range(batch.runs)))
            k += n
            yield Chunk(truth=truth, nav=nav)


def simulate(batch: Batch, duration, chunk_s=600.0, workers=None):
    """Run the whole duration and return (truth (m, 10), nav (runs, m, 11))."""
    chunks = list(stream(batch, duration, chunk_s, workers))
    if not chunks:
        return np.empty((0, len(truth_cols.TRUTH_COLUMNS))), np.empty((batch.runs, 0, strapdown.N_OUT))
    return (np.concatenate([c.truth for c in chunks]),
            np.concatenate([c.nav for c in chunks], axis=1))


def true_attitude(truth, table=None):
    """q_bn of the records (..., 4); on the turntable ``table``, the IMU's, C_bn C_bi (the
    records' ship attitude turned by the table's angles at their times)."""
    q = attitude.euler_to_quat(truth[:, truth_cols.YAW], truth[:, truth_cols.PITCH],
                               truth[:, truth_cols.ROLL])
    if table is None:
        return q
    return attitude.quat_mult(q, attitude.dcm_to_quat(table.C_bi(truth[:, truth_cols.T])))


def nav_errors(truth, nav, table=None, read=None):
    """Navigation errors (computed - true) at the record epochs.

    ``table``: the IMU's turntable (``truth.turntable.Schedule``): the strapdown's attitude is
    then the IMU's, compared with the true C_bn C_bi (the records' ship attitude turned by
    the table's angles at their times); ``read`` (..., m, 2): the table angles (A, B) the
    INS read at the records: then the ship's attitude it reports, C_in C_bi(read)^T, is
    compared with the true C_bn (``truth.turntable.Readout``).

    Returns a dict of arrays (..., m): ``north``, ``east``, ``down`` [m] (down
    from the height error), ``radial`` [m], ``dlat``, ``dlon`` [rad],
    ``v_N``, ``v_E``, ``v_D`` [m/s] and ``phi`` (..., m, 3) [rad] in the
    phi-angle convention of ``insbench.attitude``.
    """
    lat_t, lon_t, h_t = truth[:, truth_cols.LAT], truth[:, truth_cols.LON], truth[:, truth_cols.H]
    dlat = nav[..., strapdown.O_LAT] - lat_t
    dlon = nav[..., strapdown.O_LON] - lon_t
    R_N, R_E = earth.radii(lat_t)
    north = dlat * (R_N + h_t)
    east = dlon * (R_E + h_t) * np.cos(lat_t)
    q_nav = nav[..., strapdown.O_Q]
    if read is not None:  # the ship's attitude as reported, q_in (x) q_bi(read)^*, against q_bn
        q_bi = attitude.dcm_to_quat(turntable.table_dcm(read[..., 0], read[..., 1]))
        q_nav = attitude.quat_mult(q_nav, attitude.quat_conj(q_bi))
        table = None
    q_true = true_attitude(truth, table)
    return dict(
        north=north, east=east, down=-(nav[..., strapdown.O_H] - h_t), radial=np.hypot(north, east),
        dlat=dlat, dlon=dlon,
        v_N=nav[..., strapdown.O_VN] - truth[:, truth_cols.VN], v_E=nav[..., strapdown.O_VE] - truth[:, truth_cols.VE],
        v_D=nav[..., strapdown.O_VD] - truth[:, truth_cols.VD],
        phi=attitude.attitude_error(q_nav, q_true),
    )
