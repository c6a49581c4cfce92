"""Scenario files: YAML read by ``yaml_reader`` (bounded), validated by immutable pydantic models.

A scenario names the site, the IMU rate and output interval, the ship's motion, the
IMU error specification, the alignment, the navigation duration, the analysis
(covariance step, Monte-Carlo runs, seed, workers or dask scheduler) and the outputs.
Units are in the key names (``lat_deg``, ``rate_hz``, ``bias_dph``, ``speed_kn``,
``duration_h`` ...); this module converts them to SI (through ``insbench.units``) and
builds the library objects (:meth:`Scenario.trajectory`, :meth:`Scenario.imu_spec`,
:meth:`Scenario.alignment_config`).

A file may start from another: ``extends: base.yaml`` (relative to the file) takes the
base's content and puts the file's own on top (mappings merge key by key; a list or a
value replaces).  The identity (``sha256``) is that of the merged content.

Motion timeline: t = 0 starts the alignment, during which the ship holds its initial
heading and speed; the heading segments start when navigation starts.

Bad input raises :class:`ScenarioError` with one line: the file, the field path,
what was expected and what was found.  ``insbench validate`` and every command that
reads a scenario print that line and exit with status 2.  Every field is bounded by
what a ship, an IMU and a run of this bench can be, and where the error models hold
(the constants below, each with its reason); types are strict (a number is a number,
a boolean a boolean); ``cost``/``check_cost`` refuse a study whose estimated samples,
memory or covariance steps exceed the stated limits, unless allowed.
"""

import difflib
import hashlib
import json
import math
from pathlib import Path
from typing import Annotated, Literal, Optional, Union

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from . import units as u

#: the NED mechanization divides by cos(lat) (transport rate, longitude rate): refused
#: beyond this latitude, where 1/cos L exceeds 57 and the longitude rate is ill-conditioned;
#: checked at the start point and along the whole track
MAX_LAT_DEG = 89.0

# ------------------------------------------------------------------ bounds, with their reasons
# Physics: what a ship, its IMU and a run of this bench can be, and where the models hold.
#: fastest rotation [deg/s] of any kind (turn, swing, roll, pitch): a ship turns at a few deg/s
#: and rolls at up to about 20 deg/s; 60 deg/s leaves room for turntable-like test manoeuvres
#: (the paper's 13 deg/s turns)
MAX_RATE_DPS = 60.0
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
MAX_PIECES = 100_000
MAX_SINES = 16  #: sinusoids per sea-state axis
MAX_SEED = 2**63 - 1

def _field(lo, hi, description, lo_open=False, default=...):
    """A float field in [lo, hi] (or (lo, hi]), finite, with its JSON Schema description."""
    lower = {"gt": lo} if lo_open else {"ge": lo}
    return Field(default, le=hi, allow_inf_nan=False, description=description, **lower)


def _range(lo, hi, description, lo_open=False):
    """The type of such a field, for fields that share it."""
    return Annotated[float, _field(lo, hi, description, lo_open)]


DURATION_H = _range(0.0, MAX_NAV_H, "duration [h]", lo_open=True)
TURN_RATE_DPH = _range(-MAX_RATE_DPS * 3600, MAX_RATE_DPS * 3600, "turn rate [deg/h], "
                       f"|rate| <= {MAX_RATE_DPS:g} deg/s")
ANGLE_DEG = _range(-360.0, 360.0, "angle [deg]")
PERCENT = _range(0.0, 100.0, "percentile [%]")


#: settings that change no number (where and how fast to compute): left out of the identity
NOT_IDENTITY = {"analysis": ("workers", "scheduler", "batch_runs"), "outputs": ("dir", "recording")}
#: and settings that change no run's numbers (run i depends on i and these, not on how many
#: runs there are or how they are summarised): left out of the run identity, so a study grows
NOT_RUN_IDENTITY = {"": ("description",), "analysis": NOT_IDENTITY["analysis"] + ("runs", "percentiles"),
                    "outputs": NOT_IDENTITY["outputs"]}


class ScenarioError(ValueError):
    """A scenario file that cannot be used; the message is one line."""


class _Model(BaseModel):
    # strict: numbers are numbers (an int is a float; a string or a boolean is neither),
    # booleans are booleans
    model_config = ConfigDict(extra="forbid", frozen=True, strict=True)


# ------------------------------------------------------------------ site, IMU

class Site(_Model):
    lat_deg: float = _field(-MAX_LAT_DEG, MAX_LAT_DEG, "geodetic latitude [deg]")
    lon_deg: float = _field(-180.0, 360.0, "longitude [deg]", default=0.0)
    height_m: float = _field(-500.0, 10_000.0, "height above the ellipsoid [m]", default=0.0)


class Imu(_Model):
    rate_hz: float = _field(1.0, 10_000.0, "IMU sample rate [Hz]", default=100.0)
    output_interval_s: float = _field(0.0, 3600.0, "navigation output interval [s], a whole number of "
                              "samples", lo_open=True, default=60.0)

    @model_validator(mode="after")
    def _whole_samples(self):
        n = self.output_interval_s * self.rate_hz
        if abs(n - round(n)) > 1e-9 * n or round(n) < 1:
            raise ValueError(f"output_interval_s = {self.output_interval_s:g} s must be a whole number "
                             f"of IMU samples (1/{self.rate_hz:g} s)")
        return self


# ------------------------------------------------------------------ motion

class Hold(_Model):
    type: Literal["hold"]
    duration_h: DURATION_H


class Turn(_Model):
    """Constant-rate turn; positive rate turns clockwise seen from above (to starboard)."""
    type: Literal["turn"]
    rate_dph: TURN_RATE_DPH
    duration_h: DURATION_H


class TurnBy(_Model):
    """Turn by angle_deg (positive: clockwise) at rate_dps [deg/s]."""
    type: Literal["turn_by"]
    angle_deg: float = _field(-3600.0, 3600.0, "turn angle [deg], up to ten full turns")
    rate_dps: float = _field(0.0, MAX_RATE_DPS, "turn rate [deg/s]", lo_open=True)


class Swing(_Model):
    """Heading swing of +-amplitude about the base course, optionally drifting at drift_dph."""
    type: Literal["swing"]
    amplitude_deg: float = _field(0.0, 180.0, "swing amplitude [deg]", lo_open=True)
    period_h: DURATION_H
    duration_h: DURATION_H
    wave: Literal["triangle", "sine"] = "triangle"
    drift_dph: TURN_RATE_DPH = 0.0

    @property
    def peak_rate_dps(self):
        """Fastest heading rate of the swing [deg/s]."""
        k = 4.0 if self.wave == "triangle" else 2.0 * math.pi
        return k * self.amplitude_deg / (self.period_h * 3600.0) + abs(self.drift_dph) / 3600.0

    @model_validator(mode="after")
    def _rate(self):
        if self.peak_rate_dps > MAX_RATE_DPS:
            raise ValueError(f"swing turns at up to {self.peak_rate_dps:.3g} deg/s, more than "
                             f"{MAX_RATE_DPS:g} deg/s (a longer period_h or a smaller amplitude_deg)")
        return self


class Repeat(_Model):
    type: Literal["repeat"]
    count: Annotated[int, Field(ge=1, le=100_000)]
    segments: list["Segment"]


Segment = Annotated[Union[Hold, Turn, TurnBy, Swing, Repeat], Field(discriminator="type")]
Repeat.model_rebuild()


def _pieces(segments):
    """Pieces the segments expand to (repeats multiplied out, swing legs counted), computed
    without expanding them."""
    n = 0
    for s in segments:
        if isinstance(s, Repeat):
            n += s.count * _pieces(s.segments)
        elif isinstance(s, Swing) and s.wave == "triangle":
            n += 2 * math.ceil(s.duration_h / s.period_h) + 2
        else:
            n += 1
        if n > MAX_PIECES:
            return n
    return n


def _peak_rate_dps(segments):
    """Fastest heading rate [deg/s] of the segments."""
    rates = [0.0]
    for s in segments:
        if isinstance(s, Repeat):
            rates.append(_peak_rate_dps(s.segments))
        elif isinstance(s, Turn):
            rates.append(abs(s.rate_dph) / 3600.0)
        elif isinstance(s, TurnBy):
            rates.append(s.rate_dps)
        elif isinstance(s, Swing):
            rates.append(s.peak_rate_dps)
    return max(rates)


class Sine(_Model):
    amplitude: float = _field(0.0, 1.0e3, "amplitude: deg for roll and pitch, m for heave")
    period_s: float = _field(0.0, 3600.0, "period [s], at least "
                     f"{MIN_SAMPLES_PER_PERIOD} IMU samples", lo_open=True)
    phase_deg: ANGLE_DEG = 0.0


def _sines(description):
    return Field([], max_length=MAX_SINES, description=description)


class SeaState(_Model):
    roll_deg: list[Sine] = _sines(f"roll sinusoids; amplitudes sum to at most {MAX_ROLL_DEG:g} deg")
    pitch_deg: list[Sine] = _sines(f"pitch sinusoids; amplitudes sum to at most {MAX_PITCH_DEG:g} deg")
    heave_m: list[Sine] = _sines(f"heave sinusoids; amplitudes sum to at most {MAX_HEAVE_M:g} m")

    @staticmethod
    def peak_rate(sines):
        """Peak rate of a sum of sinusoids: amplitude/s (deg/s for roll and pitch)."""
        return sum(s.amplitude * 2.0 * math.pi / s.period_s for s in sines)

    @model_validator(mode="after")
    def _physical(self):
        for name, sines, limit, unit in (("roll_deg", self.roll_deg, MAX_ROLL_DEG, "deg"),
                                         ("pitch_deg", self.pitch_deg, MAX_PITCH_DEG, "deg"),
                                         ("heave_m", self.heave_m, MAX_HEAVE_M, "m")):
            total = sum(s.amplitude for s in sines)
            if total > limit:
                raise ValueError(f"{name}: amplitudes sum to {total:g} {unit}, more than {limit:g} {unit}")
        for name, sines in (("roll_deg", self.roll_deg), ("pitch_deg", self.pitch_deg)):
            if self.peak_rate(sines) > MAX_RATE_DPS:
                raise ValueError(f"{name}: turns at up to {self.peak_rate(sines):.3g} deg/s, more "
                                 f"than {MAX_RATE_DPS:g} deg/s (longer periods or smaller amplitudes)")
        acc = sum(s.amplitude * (2.0 * math.pi / s.period_s) ** 2 for s in self.heave_m)
        if acc > MAX_HEAVE_ACCEL:
            raise ValueError(f"heave_m: peak vertical acceleration {acc:.3g} m/s^2, more than 1 g")
        return self


class Motion(_Model):
    heading_deg: ANGLE_DEG = 0.0
    speed_kn: float = _field(0.0, 60.0, "speed over ground [kn]", default=0.0)
    heading_segments: list[Segment] = []
    sea_state: SeaState = SeaState()

    @model_validator(mode="after")
    def _bounded(self):
        n = _pieces(self.heading_segments)
        if n > MAX_PIECES:
            raise ValueError(f"heading_segments expand to more than {MAX_PIECES} pieces "
                             f"(repeats multiplied out)")
        return self

    @property
    def peak_rate_dps(self):
        """Fastest rotation of the ship [deg/s]: heading, roll or pitch."""
        return max(_peak_rate_dps(self.heading_segments), SeaState.peak_rate(self.sea_state.roll_deg),
                   SeaState.peak_rate(self.sea_state.pitch_deg))


# ------------------------------------------------------------------ errors

_GYRO = _range(0.0, MAX_GYRO_BIAS_DPH, "per-axis 1-sigma [deg/h]")
_ACCEL = _range(0.0, MAX_ACCEL_UG, "per-axis 1-sigma [ug]")
_TAU = _range(*GM_TAU_S, "Gauss-Markov correlation time [s]")
_SF = _range(0.0, MAX_SF_PPM, "scale factor [ppm]")
_MA = _range(0.0, MAX_MISALIGNMENT_ARCSEC, "misalignment [arcsec]")


class ErrorTerms(_Model):
    """Per-axis 1-sigma values in the field's units (the same on every axis)."""
    gyro_bias_dph: _GYRO = 0.0
    arw_dpsh: float = _field(0.0, MAX_ARW_DPSH, "angle random walk [deg/sqrt(h)]", default=0.0)
    gyro_gm_dph: _GYRO = 0.0
    gyro_gm_tau_s: _TAU = 3600.0
    gyro_sf_ppm: _SF = 0.0
    gyro_misalignment_arcsec: _MA = 0.0
    accel_bias_ug: _ACCEL = 0.0
    vrw_ug_rthz: float = _field(0.0, MAX_ACCEL_UG, "velocity random walk [ug/sqrt(Hz)]",
                                default=0.0)
    accel_gm_ug: _ACCEL = 0.0
    accel_gm_tau_s: _TAU = 3600.0
    accel_sf_ppm: _SF = 0.0
    accel_misalignment_arcsec: _MA = 0.0


PRESETS = {
    #: the paper's section 4: 30 ug, 0.0011 deg/h, 0.0011 deg/sqrt(h)
    "paper_section4": ErrorTerms(gyro_bias_dph=0.0011, arw_dpsh=0.0011, accel_bias_ug=30.0),
}


class Errors(_Model):
    """``set``: "section4" uses the ``section4`` terms (or the preset); "all" adds the terms
    given in ``additional`` (scale factors, misalignments, ...)."""
    set: Literal["section4", "all"] = "section4"
    preset: Optional[Literal["paper_section4"]] = None
    section4: Optional[ErrorTerms] = None
    additional: ErrorTerms = ErrorTerms()

    @model_validator(mode="after")
    def _one_source(self):
        if (self.preset is None) == (self.section4 is None):
            raise ValueError("give exactly one of preset and section4")
        return self

    def terms(self):
        """The error terms in effect.  An ``additional`` value replaces the section-4 one when
        it differs from the schema default (so the result survives a JSON round trip)."""
        base = PRESETS[self.preset] if self.preset else self.section4
        if self.set == "section4":
            return base
        merged = base.model_dump()
        for k, v in self.additional.model_dump().items():
            if v != ErrorTerms.model_fields[k].default:
                merged[k] = v
        return ErrorTerms(**merged)


# ------------------------------------------------------------------ alignment, analysis, outputs

class Alignment(_Model):
    method: Literal["analytic", "inertial"] = "analytic"
    duration_h: float = _field(0.0, MAX_ALIGN_H, "alignment duration [h]", True, 1.0)
    coarse_s: float = _field(0.0, MAX_ALIGN_H * 3600, "coarse window [s]", True, 300.0)
    interval_s: float = _field(0.0, 600.0, "fine-alignment update interval [s]", True, 1.0)
    velocity_sigma_mps: float = _field(*VELOCITY_SIGMA_MPS, "reference velocity noise [m/s]",
                                       default=0.01)
    position_sigma_m: float = _field(0.0, POSITION_SIGMA_M[1], "reference position noise [m] (0: "
                             f"none; else at least {POSITION_SIGMA_M[0]:g} m)", default=0.0)
    feedback_biases: bool = False
    filter_states: list[Literal["b_g", "gm_g", "sf_g", "ma_g", "b_a", "gm_a", "sf_a", "ma_a"]] = ["b_g"]

    @model_validator(mode="after")
    def _coarse_inside(self):
        if self.coarse_s >= self.duration_h * 3600.0:
            raise ValueError(f"coarse_s = {self.coarse_s:g} s must be shorter than duration_h = "
                             f"{self.duration_h:g} h")
        if 0.0 < self.position_sigma_m < POSITION_SIGMA_M[0]:
            raise ValueError(f"position_sigma_m = {self.position_sigma_m:g} m: give 0 (no position "
                             f"aiding) or at least {POSITION_SIGMA_M[0]:g} m")
        return self


class Navigation(_Model):
    duration_h: DURATION_H = 24.0


class Analysis(_Model):
    covariance_step_s: float = _field(0.1, 3600.0, "covariance analysis step [s]", default=10.0)
    runs: Annotated[int, Field(ge=0, le=100_000)] = 100
    seed: Annotated[int, Field(ge=0, le=MAX_SEED)] = 0
    workers: Optional[Annotated[int, Field(ge=1, le=1024)]] = None
    scheduler: Optional[Annotated[str, Field(pattern=r"^(tcp|tls)://[A-Za-z0-9_.\[\]:-]+$",
                                             max_length=300)]] = None
    batch_runs: Optional[Annotated[int, Field(ge=1, le=1024)]] = None  # default: runs/workers, <= 64
    percentiles: list[PERCENT] = Field([5.0, 50.0, 95.0], max_length=20)


class Outputs(_Model):
    #: default: results/<scenario name>; no control characters
    dir: Optional[Annotated[str, Field(pattern=r"^[^\x00-\x1f\x7f]+$", max_length=1024)]] = None
    recording: bool = True
    decimation_s: float = _field(0.0, 86_400.0, "decimation of the stored histories [s]",
                                 lo_open=True, default=60.0)


class Scenario(_Model):
    #: a safe identifier: the default output directory is results/<name>
    name: Annotated[str, Field(pattern=r"^[A-Za-z0-9_][A-Za-z0-9_.-]*$", max_length=100)]
    description: Annotated[str, Field(max_length=10_000)] = ""
    site: Site
    imu: Imu = Imu()
    motion: Motion = Motion()
    errors: Errors
    alignment: Alignment = Alignment()
    navigation: Navigation = Navigation()
    analysis: Analysis = Analysis()
    outputs: Outputs = Outputs()

    @model_validator(mode="after")
    def _consistent(self):
        dt = 1.0 / self.imu.rate_hz
        checks = [("alignment.interval_s", self.alignment.interval_s, dt, "IMU samples"),
                  ("alignment.coarse_s", self.alignment.coarse_s, self.alignment.interval_s,
                   "alignment intervals"),
                  ("alignment.duration_h", self.alignment.duration_h * 3600.0,
                   self.alignment.interval_s, "alignment intervals"),
                  ("alignment.duration_h", self.alignment.duration_h * 3600.0,
                   self.imu.output_interval_s, "output intervals"),
                  ("navigation.duration_h", self.navigation.duration_h * 3600.0,
                   self.analysis.covariance_step_s, "covariance steps"),
                  ("alignment.duration_h", self.alignment.duration_h * 3600.0,
                   self.analysis.covariance_step_s, "covariance steps"),
                  ("outputs.decimation_s", self.outputs.decimation_s, self.imu.output_interval_s,
                   "output intervals"),
                  ("navigation.duration_h", self.navigation.duration_h * 3600.0,
                   self.outputs.decimation_s, "decimation intervals")]
        for name, x, unit, what in checks:
            k = x / unit
            if abs(k - round(k)) > 1e-9 * max(1.0, k) or round(k) < 1:
                raise ValueError(f"{name} = {x:g} s must be a whole number of {what} ({unit:g} s)")
        sea = self.motion.sea_state
        for axis in ("roll_deg", "pitch_deg", "heave_m"):
            for i, s in enumerate(getattr(sea, axis)):
                if s.period_s < MIN_SAMPLES_PER_PERIOD * dt:
                    raise ValueError(f"motion.sea_state.{axis}.{i}.period_s = {s.period_s:g} s is "
                                     f"shorter than {MIN_SAMPLES_PER_PERIOD} IMU samples "
                                     f"({MIN_SAMPLES_PER_PERIOD * dt:g} s): aliased")
        rot = self.motion.peak_rate_dps * u.DPS * dt
        if rot > MAX_ROTATION_PER_SAMPLE:
            raise ValueError(f"the ship turns by up to {rot:.3g} rad per IMU sample, more than "
                             f"{MAX_ROTATION_PER_SAMPLE:g} rad (raise imu.rate_hz to at least "
                             f"{math.ceil(self.motion.peak_rate_dps * u.DPS / MAX_ROTATION_PER_SAMPLE):d} Hz)")
        return self

    # -------------------------------------------------------------- to the library

    def profile(self):
        """The MotionProfile, alignment phase in front (see the module docstring)."""
        from . import trajectory as tr
        from .motions import after_alignment
        m = self.motion
        sea = tr.SeaState(
            roll=tuple(tr.Sinusoid(s.amplitude * u.DEG, s.period_s, s.phase_deg * u.DEG)
                       for s in m.sea_state.roll_deg),
            pitch=tuple(tr.Sinusoid(s.amplitude * u.DEG, s.period_s, s.phase_deg * u.DEG)
                        for s in m.sea_state.pitch_deg),
            heave=tuple(tr.Sinusoid(s.amplitude, s.period_s, s.phase_deg * u.DEG)
                        for s in m.sea_state.heave_m))
        prof = tr.MotionProfile(
            lat=self.site.lat_deg * u.DEG, lon=self.site.lon_deg * u.DEG, height=self.site.height_m,
            heading=m.heading_deg * u.DEG, speed=m.speed_kn * u.KNOT,
            heading_segments=tuple(_segment(s) for s in m.heading_segments), sea=sea)
        return after_alignment(prof, self.alignment.duration_h * u.HOUR)

    def trajectory(self):
        from .trajectory import Trajectory
        return Trajectory(self.profile())

    def imu_spec(self):
        from .imu_model import ImuSpec
        return ImuSpec.from_field_units(**self.errors.terms().model_dump())

    def alignment_config(self):
        from .alignment import AlignmentConfig
        a = self.alignment
        return AlignmentConfig(duration=a.duration_h * u.HOUR, coarse=a.coarse_s,
                               interval=a.interval_s, velocity_sigma=a.velocity_sigma_mps,
                               position_sigma=a.position_sigma_m, method=a.method,
                               feedback_biases=a.feedback_biases,
                               filter_states=tuple(a.filter_states))

    @property
    def dt(self):
        return 1.0 / self.imu.rate_hz

    @property
    def out_every(self):
        return int(round(self.imu.output_interval_s * self.imu.rate_hz))

    @property
    def navigate_s(self):
        return self.navigation.duration_h * u.HOUR

    def canonical_json(self):
        return json.dumps(self.model_dump(mode="json"), sort_keys=True, separators=(",", ":"))

    def _digest(self, leave_out):
        d = self.model_dump(mode="json")
        for section, keys in leave_out.items():
            for k in keys:
                (d[section] if section else d).pop(k, None)
        text = json.dumps(d, sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()

    def sha256(self):
        """Identity of the scenario's results: its content without formatting, comments, or the
        settings that only say where and how fast to compute (workers, scheduler, ...)."""
        return self._digest(NOT_IDENTITY)

    def run_identity(self):
        """Identity of each run's numbers: the sha256 without the settings that change no
        run (the description, the number of runs, the percentiles summarised)."""
        return self._digest(NOT_RUN_IDENTITY)

    def with_analysis(self, **changes):
        return self.model_copy(update={"analysis": self.analysis.model_copy(update=changes)})

    def with_errors_set(self, which):
        return self.model_copy(update={"errors": self.errors.model_copy(update={"set": which})})


def _segment(s):
    from . import trajectory as tr
    if isinstance(s, Hold):
        return tr.Hold(s.duration_h * u.HOUR)
    if isinstance(s, Turn):
        return tr.Turn(s.rate_dph * u.DPH, s.duration_h * u.HOUR)
    if isinstance(s, TurnBy):
        return tr.TurnBy(s.angle_deg * u.DEG, s.rate_dps * u.DPS)
    if isinstance(s, Swing):
        return tr.Swing(s.amplitude_deg * u.DEG, s.period_h * u.HOUR, s.duration_h * u.HOUR,
                        wave=s.wave, drift_rate=s.drift_dph * u.DPH)
    return tr.Repeat(tuple(_segment(x) for x in s.segments), s.count)


# ------------------------------------------------------------------ loading

def _describe(value):
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


_TAGS = ("hold", "turn", "turn_by", "swing", "repeat")


def _loc(e):
    return [x for x in e["loc"] if not (isinstance(x, str) and x in _TAGS)]


def _one_line(path, err: ValidationError):
    """The first problem as one line; an unknown key first, with the near miss if any."""
    errors = sorted(err.errors(), key=lambda e: e["type"] != "extra_forbidden")
    e = errors[0]
    loc = _loc(e)
    field = ".".join(str(x) for x in loc)
    extra = f" (and {len(errors) - 1} more)" if len(errors) > 1 else ""
    if e["type"] == "extra_forbidden":
        missing = [str(_loc(m)[-1]) for m in errors
                   if m["type"] == "missing" and _loc(m)[:-1] == loc[:-1]]
        near = difflib.get_close_matches(str(loc[-1]), missing, n=1)
        hint = f"; did you mean {near[0]!r}?" if near else " (not in the schema; see `insbench schema`)"
        return f"{path}: {field}: unknown key{hint}{extra}"
    msg = e["msg"].replace("Value error, ", "")
    found = "" if e["type"] in ("missing", "value_error") else f", found {_describe(e.get('input'))}"
    return f"{path}: {field + ': ' if field else ''}{msg}{found}{extra}"


#: ``extends:`` chains at most this long (a row extends a base that may extend another)
MAX_EXTENDS = 4


def _read(path):
    """The text of a scenario (or base) file; ScenarioError (one line) if unreadable."""
    from .yaml_reader import MAX_BYTES
    p = Path(path)
    if not p.exists():
        raise ScenarioError(f"{path}: no such file")
    if not p.is_file():
        raise ScenarioError(f"{path}: is not a file (a directory?)")
    try:
        if p.stat().st_size > MAX_BYTES:
            raise ScenarioError(f"{path}: larger than {MAX_BYTES // 1024} KiB; not a scenario file")
        return p.read_bytes().decode("utf-8")
    except UnicodeDecodeError as e:
        raise ScenarioError(f"{path}: not UTF-8 text (byte {e.start})") from None
    except OSError as e:
        raise ScenarioError(f"{path}: cannot read: {e.strerror}") from None


def load(path):
    """Read and validate a scenario file; raise ScenarioError (one line) on any problem."""
    return loads(_read(path), path)


def _parse(text, path):
    """The mapping of one YAML document (``yaml_reader``: bounded, duplicate keys refused)."""
    from . import yaml_reader
    try:
        data = yaml_reader.load(text)
    except yaml_reader.YamlLimitError as e:
        raise ScenarioError(f"{path}: YAML: {e}") from None
    except yaml.MarkedYAMLError as e:
        mark = e.problem_mark
        where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark else ""
        raise ScenarioError(f"{path}: YAML error: {where}{e.problem or e}") from None
    except (yaml.YAMLError, ValueError) as e:
        raise ScenarioError(f"{path}: YAML error: {(str(e).splitlines() or [''])[0]}") from None
    if data is None:
        raise ScenarioError(f"{path}: empty file, expected a mapping with name, site, errors, ...")
    if not isinstance(data, dict):
        raise ScenarioError(f"{path}: (top level): expected a mapping, found a "
                            f"{type(data).__name__}")
    _reject_non_finite(data, path, [])
    return data


def _merge(base, over):
    """``over`` on top of ``base``: mappings merge key by key, anything else is replaced."""
    out = dict(base)
    for k, v in over.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def _extended(data, path, chain=()):
    """Resolve ``extends: FILE`` (relative to the file that says it): the base's content with
    this file's on top, recursively, at most ``MAX_EXTENDS`` deep and without cycles."""
    if "extends" not in data:
        return data
    ref = data["extends"]
    if not isinstance(ref, str) or not ref:
        raise ScenarioError(f"{path}: extends: expected the path of a base scenario file, found "
                            f"{_describe(ref)}")
    here = Path(path).parent if path != "<string>" else Path.cwd()
    base_path = (here / ref).resolve()
    chain = chain + (Path(path).resolve() if path != "<string>" else path,)
    if base_path in chain:
        raise ScenarioError(f"{path}: extends: {ref} extends this file again (a cycle)")
    if len(chain) > MAX_EXTENDS:
        raise ScenarioError(f"{path}: extends: more than {MAX_EXTENDS} files deep")
    try:
        base = _extended(_parse(_read(base_path), base_path), base_path, chain)
    except ScenarioError as e:  # name the file that extends, then the base's own problem
        raise ScenarioError(f"{path}: extends: {e}") from None
    return _merge(base, {k: v for k, v in data.items() if k != "extends"})


def loads(text, path="<string>"):
    """Parse (``yaml_reader``: bounded, duplicate keys refused), resolve ``extends:``,
    validate, and check the track stays inside the latitude limit; raise ScenarioError
    (one line) on any problem."""
    data = _extended(_parse(text, path), path)
    try:
        sc = Scenario.model_validate(data)
    except ValidationError as e:
        raise ScenarioError(_one_line(path, e)) from None
    _check_track(sc, path)
    return sc


#: spacing [s] of the latitude check along the track; at 60 kn the ship moves 0.017 deg in it
TRACK_CHECK_S = 60.0


def _check_track(sc, path):
    """|lat| <= MAX_LAT_DEG along the whole track (alignment and navigation), not only at
    the start: the NED mechanization fails near the poles."""
    if sc.motion.speed_kn == 0.0:
        return
    import numpy as np
    from .trajectory import LAT
    end = (sc.alignment.duration_h + sc.navigation.duration_h) * u.HOUR
    times = np.append(np.arange(0.0, end, TRACK_CHECK_S), end)
    lat = sc.trajectory().at(times, max_step=TRACK_CHECK_S)[:, LAT] / u.DEG
    over = np.abs(lat) > MAX_LAT_DEG
    if over.any():
        k = int(np.argmax(over))
        raise ScenarioError(f"{path}: motion: the track reaches latitude {lat[k]:.3f} deg at "
                            f"t = {times[k] / u.HOUR:.1f} h, beyond +-{MAX_LAT_DEG:g} deg "
                            f"(the NED mechanization divides by cos lat)")


# ------------------------------------------------------------------ cost guard

#: IMU samples of one run: about 15 min of one core at 1e7 samples/s
MAX_SAMPLES_PER_RUN = 1.0e10
#: IMU samples of the whole Monte-Carlo: about 14 h on this bench's 2 cores
MAX_SAMPLES = 1.0e12
#: estimated peak memory [bytes] of a study: a third of this bench's 24 GiB machine
MAX_MEMORY = 8 * 2**30
#: covariance steps (navigation steps plus alignment updates), each an exact discretisation
MAX_COVARIANCE_STEPS = 1.0e6
_STATE_SIZE = {"b_g": 3, "gm_g": 3, "sf_g": 3, "ma_g": 6, "b_a": 3, "gm_a": 3, "sf_a": 3, "ma_a": 6}


def cost(sc: Scenario, workers=None):
    """Estimated cost of the scenario's study (an estimate from the array sizes, not a
    measurement): IMU samples per run and in all, peak memory [bytes] (the batches in
    flight, the alignment filter, one batch and the epoch chunks of the summary: not
    growing with the runs), the batch files' size on disk [bytes], and covariance steps."""
    import os
    workers = workers or sc.analysis.workers or os.cpu_count() or 1
    runs = sc.analysis.runs
    align_s, nav_s = sc.alignment.duration_h * u.HOUR, sc.navigate_s
    per_run = (align_s + nav_s) * sc.imu.rate_hz
    batch = sc.analysis.batch_runs or max(1, min(64, -(-runs // workers)))
    in_flight = min(workers, max(1, -(-runs // batch))) * min(batch, max(runs, 1))
    n_out = nav_s / sc.imu.output_interval_s + 1
    n_dec = nav_s / sc.outputs.decimation_s + 1
    J = (align_s - sc.alignment.coarse_s) / sc.alignment.interval_s
    n_f = 9 + sum(_STATE_SIZE[s] for s in sc.alignment.filter_states)
    disk = 8.0 * runs * n_dec * 12  # the decimated histories in the batch files (10 series)
    memory = 8.0 * (in_flight * n_out * 24  # navigation records, errors, decimation
                    + workers * n_out * 10  # truth records
                    + in_flight * J * (3 + n_f + 4)  # alignment records
                    + (workers + 1) * J * 3 * n_f ** 2  # the filter sequence (P, Phi, K)
                    + min(batch, max(runs, 1)) * n_dec * 12)  # one batch read back
    from .storage import CHUNK_BYTES
    memory += min(disk, 2.0 * CHUNK_BYTES)  # the summary's epoch chunk and its statistics
    steps = nav_s / sc.analysis.covariance_step_s + J
    return {"samples_per_run": per_run, "samples": per_run * runs, "memory_bytes": memory,
            "disk_bytes": disk, "covariance_steps": steps}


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


def _reject_non_finite(x, path, loc):
    """YAML's .nan/.inf reach floats; say where, before pydantic's less direct message."""
    if isinstance(x, dict):
        for k, v in x.items():
            _reject_non_finite(v, path, loc + [str(k)])
    elif isinstance(x, list):
        for i, v in enumerate(x):
            _reject_non_finite(v, path, loc + [str(i)])
    elif isinstance(x, float) and not math.isfinite(x):
        raise ScenarioError(f"{path}: {'.'.join(loc)}: expected a finite number, found {x}")


def json_schema():
    return Scenario.model_json_schema()
