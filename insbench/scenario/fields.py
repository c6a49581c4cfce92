"""The scenario's field vocabulary: the bounds of every field, each with its reason, the
strict base model and the bounded float fields the sections are written in.

``Model`` is strict (a number is a number, a boolean a boolean), frozen and refuses
unknown keys; ``bounded_field(lo, hi, description)`` a finite float field in [lo, hi]
(or (lo, hi]) with its JSON Schema description, ``bounded`` the type of such a field for
fields that share it.  The sections: ``scenario.schema`` and ``scenario.aiding``.
"""

from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field


class Model(BaseModel):
    """The base of every section."""
    # strict: numbers are numbers (an int is a float; a string or a boolean is neither),
    # booleans are booleans
    model_config = ConfigDict(extra="forbid", frozen=True, strict=True)


# ------------------------------------------------------------------ bounds, with their reasons
# Physics: what a ship, its IMU and a run of this bench can be, and where the models hold.
#: fastest rotation [deg/s] of any kind (turn, swing, roll, pitch): a ship turns at a few deg/s
#: and rolls at up to about 20 deg/s; 60 deg/s leaves room for turntable-like test manoeuvres
#: (the paper's 13 deg/s turns)
MAX_RATE_DPS = 60.0
#: a turntable's stop angles [deg]: within one turn of the zero position either way (a
#: sequence's stops are positions of the table, not turns to make: 1e300 deg validated and ran)
MAX_TABLE_ANGLE_DEG = 360.0
#: the shortest mean duration [s] of a turntable's pieces (its ramps, coasts and dwells) over
#: one period of its sequence: a real table's legs last seconds; shorter pieces split each
#: IMU sample of the truth into many (it integrates every smooth piece exactly), and an
#: alternating swing of 1e-9 deg validated and then ran for hours
MIN_TABLE_PIECE_S = 0.1
#: rotation per IMU sample [rad]: the two-sample coning/sculling corrections and the
#: strapdown's small-angle series are accurate to well below the IMU errors only for small
#: rotations per sample
MAX_ROTATION_PER_SAMPLE = 0.1
#: samples per period of any sea-state sinusoid: fewer alias the motion (Nyquist is 2)
#: and break the two-sample coning/sculling algorithm
MIN_SAMPLES_PER_PERIOD = 10
#: summed roll amplitudes [deg]: ships capsize well before 45 deg
MAX_ROLL_DEG = 45.0
#: summed pitch amplitudes [deg]: ships pitch below 15 deg; 30 deg keeps the ZYX Euler angles
#: far from their +-90 deg pitch singularity
MAX_PITCH_DEG = 30.0
#: summed heave amplitudes [m]: the largest ocean waves (30 m crest to trough)
MAX_HEAVE_M = 20.0
#: peak heave acceleration [m/s^2], sum of A (2 pi / T)^2: beyond 1 g the ship leaves the water
MAX_HEAVE_ACCEL = 9.80665
#: gyro bias and Gauss-Markov sigma [deg/h]: gyrocompassing resolves heading to about
#: eps / (omega_ie cos L); beyond 0.1 omega_ie (1.5 deg/h) the heading error (~7 deg at 36 N)
#: leaves the small-angle error model that the filter and the covariance analysis linearise
MAX_GYRO_BIAS_DPH = 1.5
#: angle random walk [deg/sqrt(h)]: the same gyrocompassing limit over a 1 h alignment
MAX_ARW_DPSH = 1.0
#: accelerometer bias, Gauss-Markov sigma and VRW [ug, ug/sqrt(Hz)]: levelling tilts by b/g;
#: 1e4 ug (10 mg) keeps the tilt at 0.01 rad, inside the small-angle model
MAX_ACCEL_UG = 1.0e4
#: scale factor [ppm] and misalignment [arcsec]: first-order error model (1 % and 1 deg)
MAX_SF_PPM = 1.0e4
MAX_MISALIGNMENT_ARCSEC = 3600.0
#: Gauss-Markov correlation time [s]: below 1 s it is white noise (give it as ARW/VRW);
#: above 1e7 s (four months) a bias
GM_TAU_S = (1.0, 1.0e7)
#: durations [h]: navigation up to 30 days (the schema's long-endurance limit), alignment up
#: to 3 days (a ship's alignment at the quay takes hours)
MAX_NAV_H, MAX_ALIGN_H = 24.0 * 30, 72.0
#: zero-velocity / reference velocity noise [m/s]: a quay to a drifting ship
VELOCITY_SIGMA_MPS = (1.0e-6, 10.0)
#: reference position noise [m] (0: no position aiding): millimetres to 10 km
POSITION_SIGMA_M = (1.0e-3, 1.0e4)
#: pieces a heading profile may expand to (repeats and swing legs counted): the truth keeps
#: every piece in memory
#: the damped vertical loop's time constant [s]: faster than a few IMU samples is not a loop,
#: slower than the vertical instability's sqrt(R/2g) ~ 570 s by far does not damp it
VERTICAL_TAU_S = (1.0, 1.0e4)
#: lever arms within a ship's length
MAX_LEVER_ARM_M = 300.0
#: aid rates: from one fix in an hour to a fast receiver
AID_RATE_HZ = (1.0 / 3600.0, 100.0)
#: GNSS position sigma: up to a coarse, degraded fix
MAX_GNSS_SIGMA_M = 1.0e3
#: ship speed [kn]: the fastest craft; and acceleration [m/s^2]: a planing craft reaches
#: about 1 m/s^2, a ship far less
MAX_SPEED_KN = 60.0
MAX_SHIP_ACCEL = 2.0
#: sea currents: the strongest tidal streams are about 10 kn
MAX_CURRENT_KN = 12.0
MAX_PIECES = 100_000
MAX_SINES = 16  #: sinusoids per sea-state axis
MAX_SEED = 2**63 - 1
#: local worker processes of one study (a scenario's analysis.workers, --workers): far more
#: than any machine has cores; each process holds its own copy of a batch
MAX_WORKERS = 1024

def bounded_field(lo, hi, description, lo_open=False, default=...):
    """A float field in [lo, hi] (or (lo, hi]), finite, with its JSON Schema description."""
    lower = {"gt": lo} if lo_open else {"ge": lo}
    return Field(default, le=hi, allow_inf_nan=False, description=description, **lower)


def bounded(lo, hi, description, lo_open=False):
    """The type of such a field, for fields that share it."""
    return Annotated[float, bounded_field(lo, hi, description, lo_open)]


DURATION_H = bounded(0.0, MAX_NAV_H, "duration [h]", lo_open=True)
TURN_RATE_DPS = bounded(-MAX_RATE_DPS, MAX_RATE_DPS, "turn rate [deg/s], positive clockwise "
                       "seen from above")
#: keys renamed for one unit per kind (turn rates in deg/s): (segment type, old key) ->
#: (new key, factor from the old unit to the new); the old names are read with a
#: deprecation notice (``files.renamed``)
RENAMED = {("turn", "rate_dph"): ("rate_dps", 1.0 / 3600.0),
           ("swing", "drift_dph"): ("drift_dps", 1.0 / 3600.0)}
ANGLE_DEG = bounded(-360.0, 360.0, "angle [deg]")
PERCENT = bounded(0.0, 100.0, "percentile [%]")
