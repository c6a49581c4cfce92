"""Seeding: one independent, reproducible random stream per run and purpose.

Run i draws everything from ``SeedSequence(seed, spawn_key=(i, IMU_STREAM))`` (IMU errors)
and ``(i, AIDING_STREAM)`` (aiding noise) -- the children ``SeedSequence(seed).spawn``
would give -- so a run's numbers depend on its index only, not on the batch it is in, the
number of workers, or the order batches finish.
"""

import numpy as np

#: spawn-key purposes of a run's streams: the IMU errors, the alignment's reference noise,
#: one per navigation aid, and the table's encoders
IMU_STREAM, AIDING_STREAM, GNSS_STREAM, SPEED_LOG_STREAM, DVL_STREAM = 0, 1, 2, 3, 4
#: the turntable's encoders (``truth.turntable.Readout.read``)
ENCODER_STREAM = 5
#: the gravity field's random part along the track (``truth.gravity.AlongTrack``)
GRAVITY_STREAM = 6
#: purposes below this are insbench's; an aid plug-in takes one of its own above
#: (``aid_registry.register``)
RESERVED_STREAMS = 16


def run_streams(seed, i):
    """(imu, aiding) Generators of run i."""
    return (np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(i, IMU_STREAM))),
            np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(i, AIDING_STREAM))))


def purpose_stream(seed, i, purpose):
    """The Generator of run i for ``purpose``: an aid's (``GNSS_STREAM``, ...) or the table's
    encoders' (``ENCODER_STREAM``)."""
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(i, purpose)))
