"""The cost guard: a study's estimated samples, memory, disk and covariance steps, and limits."""

import os

from insbench import units as u
from insbench.estimation.errormodel import N_NAV, SENSOR_BLOCKS
from insbench.runs.storage import CHUNK_BYTES
from insbench.scenario import Scenario, ScenarioError

#: IMU samples of one run: about 15 min of one core at 1e7 samples/s
MAX_SAMPLES_PER_RUN = 1.0e10
#: IMU samples of the whole Monte-Carlo: about 14 h on this bench's 2 cores
MAX_SAMPLES = 1.0e12
#: estimated peak memory [bytes] of a study: a third of this bench's 24 GiB machine
MAX_MEMORY = 8 * 2**30
#: covariance steps (navigation steps plus alignment updates), each an exact discretisation
MAX_COVARIANCE_STEPS = 1.0e6
_STATE_SIZE = {name: size for name, size, _, _ in SENSOR_BLOCKS}


def cost(sc: Scenario, workers=None):
    """Estimated cost of the scenario's study (an estimate from the array sizes, not a
    measurement): IMU samples per run and in all, peak memory [bytes] (the batches in
    flight, the alignment filter, one batch and the epoch chunks of the summary: not
    growing with the runs), the batch files' size on disk [bytes], and covariance steps."""

    workers = workers or sc.analysis.workers or os.cpu_count() or 1
    runs = sc.analysis.runs
    align_s, nav_s = sc.alignment.duration_h * u.HOUR, sc.navigate_s
    per_run = (align_s + nav_s) * sc.imu.rate_hz
    batch = sc.analysis.batch_runs or max(1, min(64, -(-runs // workers)))
    in_flight = min(workers, max(1, -(-runs // batch))) * min(batch, max(runs, 1))
    n_out = nav_s / sc.imu.output_interval_s + 1
    n_dec = nav_s / sc.outputs.decimation_s + 1
    J = (align_s - sc.alignment.coarse_s) / sc.alignment.interval_s
    n_f = N_NAV + sum(_STATE_SIZE[s] for s in sc.alignment.filter_states)
    disk = 8.0 * runs * n_dec * 12  # the decimated histories in the batch files (10 series)
    memory = 8.0 * (in_flight * n_out * 24  # navigation records, errors, decimation
                    + workers * n_out * 10  # truth records
                    + in_flight * J * (3 + n_f + 4)  # alignment records
                    + (workers + 1) * J * 3 * n_f ** 2  # the filter sequence (P, Phi, K)
                    + min(batch, max(runs, 1)) * n_dec * 12  # one batch read back
                    + (in_flight * n_out * 11 if sc.aiding is not None else 0))  # filter variances
    memory += min(disk, 2.0 * CHUNK_BYTES)  # the summary's epoch chunk and its statistics
    memory += _gravity_memory(sc, workers, in_flight, (align_s - sc.alignment.coarse_s) * sc.imu.rate_hz)
    steps = nav_s / sc.analysis.covariance_step_s + J
    return {"samples_per_run": per_run, "samples": per_run * runs, "memory_bytes": memory,
            "disk_bytes": disk, "covariance_steps": steps}


def _gravity_memory(sc: Scenario, workers, in_flight, align_samples):
    """[bytes] what a gravity field adds: each run's drawn field (``truth.gravity.AlongTrack``:
    9 doubles per node, ``NODES_PER_CORRELATION`` nodes per correlation distance along the
    track at the peak speed) and, per worker, the fine alignment's IMU attitudes and truth
    records at every sample (9 + 10 doubles)."""
    if sc.gravity is None:
        return 0.0
    from insbench.truth.gravity import NODES_PER_CORRELATION, ORDER
    memory = 8.0 * workers * align_samples * (9 + 10)
    if sc.gravity.model == "gauss_markov3":
        track_m = sc.motion.peak_speed_kn * u.KNOT * (sc.alignment.duration_h * u.HOUR + sc.navigate_s)
        nodes = track_m / (sc.gravity.correlation_km * u.KM / NODES_PER_CORRELATION) + 2
        memory += 8.0 * in_flight * nodes * 3 * ORDER
    return memory


def check_cost(sc: Scenario, path, workers=None):
    """Raise ScenarioError (one line, with the estimate) if the study exceeds a cost limit."""
    c = cost(sc, workers)
    limits = [("samples_per_run", MAX_SAMPLES_PER_RUN, "IMU samples per run", "imu.rate_hz or the durations"),
              ("samples", MAX_SAMPLES, "IMU samples in all runs", "analysis.runs"),
              ("memory_bytes", MAX_MEMORY, "bytes of memory", "outputs.decimation_s, imu.output_interval_s "
               "or analysis.batch_runs"),
              ("covariance_steps", MAX_COVARIANCE_STEPS, "covariance steps",
               "analysis.covariance_step_s or alignment.interval_s")]
    for key, limit, what, knob in limits:
        if c[key] > limit:
            raise ScenarioError(f"{path}: too large: about {c[key]:.3g} {what}, over the limit of "
                                f"{limit:.3g} (reduce {knob}, or pass --allow-large)")
    return c
