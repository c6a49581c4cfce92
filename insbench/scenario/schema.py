"""The scenario schema: immutable, strict pydantic models of what a scenario file says.

A scenario names the site, the IMU rate and output interval, the ship's motion, the
IMU error specification, the alignment, the navigation (duration, vertical channel), the
analysis (covariance step, Monte-Carlo runs, seed, workers or dask scheduler) and the
outputs.  Units are in the key names (``lat_deg``, ``rate_hz``, ``bias_dph``, ``speed_kn``,
``duration_h`` ...); the models convert them to SI (through ``insbench.units``), each to
its library object with one method (:meth:`Scenario.trajectory`, :meth:`Scenario.imu_spec`,
:meth:`Scenario.alignment_config`, :meth:`Scenario.timing`, :meth:`Scenario.vertical`).
The motion's classes (``HoldSegment`` ... ``SeaStateSection``) are named apart from the
library's ``truth.trajectory`` classes they convert to (``to_segment``, ``to_sea_state``).

Motion timeline: t = 0 starts the alignment, during which the ship holds its initial
heading and speed; the heading segments start when navigation starts.

Every field is bounded by what a ship, an IMU and a run of this bench can be, and where the
error models hold (the constants below, each with its reason); types are strict (a number
is a number, a boolean a boolean): ``scenario.fields``; the aids' section:
``scenario.aiding``.  Reading files: ``insbench.scenario.files``; the cost guard:
``insbench.runs.cost``.
"""

import hashlib
import json
import math
from typing import Annotated, Literal, Optional, Union

from pydantic import Field, model_validator

from insbench import units as u
from insbench.earth import MAX_LAT_DEG  # (the bound of every latitude; scenario.files too)
from insbench.errors import UserError
from insbench.scenario.aiding import Aiding, OutagesSection
from insbench.scenario.gravity import GravitySection
from insbench.scenario.fields import (
    ANGLE_DEG, DURATION_H, GM_TAU_S, MAX_ACCEL_UG, MAX_ALIGN_H, MAX_ARW_DPSH, MAX_GYRO_BIAS_DPH,
    MAX_HEAVE_ACCEL, MAX_HEAVE_M, MAX_MISALIGNMENT_ARCSEC, MAX_PIECES, MAX_PITCH_DEG, MAX_RATE_DPS,
    MAX_ROLL_DEG, MAX_ROTATION_PER_SAMPLE, MAX_SF_PPM, MAX_SHIP_ACCEL, MAX_SINES, MAX_SPEED_KN,
    MIN_SAMPLES_PER_PERIOD, MIN_TABLE_PIECE_S, PERCENT, POSITION_SIGMA_M, MAX_TABLE_ANGLE_DEG,
    TURN_RATE_DPS, VELOCITY_SIGMA_MPS, VERTICAL_TAU_S, MAX_SEED, MAX_WORKERS, Model, bounded,
    bounded_field)
from insbench.timing import Timing, whole


#: settings that change no number (where and how fast to compute): left out of the identity
NOT_IDENTITY = {"analysis": ("workers", "scheduler", "batch_runs"), "outputs": ("dir", "recording"),
                "filter": ("time_limit_s",)}
#: fields added after results were first stored: left out of both identities while at their
#: default, so that the results of a scenario that does not use them keep their identity
ADDED_DEFAULTS = {"navigation": {"vertical_channel": "hold", "vertical_tau_s": 100.0},
                  "alignment": {"heading_offset_deg": 0.0},
                  "motion": {"speed_segments": []},
                  "aiding": {"plugins": []},
                  "": {"aiding": None, "filter": None, "turntable": None, "gravity": None}}
#: and settings that change no run's numbers (run i depends on i and these, not on how many
#: runs there are or how they are summarised): left out of the run identity, so a study grows
NOT_RUN_IDENTITY = {"": ("description",), "analysis": NOT_IDENTITY["analysis"] + ("runs", "percentiles"),
                    "outputs": NOT_IDENTITY["outputs"], "filter": NOT_IDENTITY["filter"]}


class ScenarioError(UserError, ValueError):
    """A scenario file that cannot be used; the message is one line."""


class ScenarioDeprecation(FutureWarning):
    """A scenario file that says something in an old way (a renamed key); one line."""


# ------------------------------------------------------------------ site, IMU

class Site(Model):
    lat_deg: float = bounded_field(-MAX_LAT_DEG, MAX_LAT_DEG, "geodetic latitude [deg]")
    lon_deg: float = bounded_field(-180.0, 360.0, "longitude [deg]", default=0.0)
    height_m: float = bounded_field(-500.0, 10_000.0, "height above the ellipsoid [m]", default=0.0)


class Imu(Model):
    rate_hz: float = bounded_field(1.0, 10_000.0, "IMU sample rate [Hz]", default=100.0)
    output_interval_s: float = bounded_field(0.0, 3600.0, "navigation output interval [s], a whole number of "
                              "samples", lo_open=True, default=60.0)

    @model_validator(mode="after")
    def _whole_samples(self):
        whole(self.output_interval_s, 1.0 / self.rate_hz, "output_interval_s",
              f"IMU samples (1/{self.rate_hz:g} s)")
        return self


# ------------------------------------------------------------------ motion

class HoldSegment(Model):
    type: Literal["hold"] = Field(description="hold the heading (or speed) for duration_h")
    duration_h: DURATION_H

    def to_segment(self):
        from insbench.truth import trajectory
        return trajectory.Hold(self.duration_h * u.HOUR)


class TurnSegment(Model):
    """Constant-rate turn; positive rate turns clockwise seen from above (to starboard)."""
    type: Literal["turn"] = Field(description="turn at rate_dps for duration_h")
    rate_dps: TURN_RATE_DPS
    duration_h: DURATION_H

    def to_segment(self):
        from insbench.truth import trajectory
        return trajectory.Turn(self.rate_dps * u.DPS, self.duration_h * u.HOUR)


class TurnBySegment(Model):
    """TurnSegment by angle_deg (positive: clockwise) at rate_dps [deg/s]."""
    type: Literal["turn_by"] = Field(description="turn by angle_deg at rate_dps")
    angle_deg: float = bounded_field(-3600.0, 3600.0, "turn angle [deg], up to ten full turns")
    rate_dps: float = bounded_field(0.0, MAX_RATE_DPS, "turn rate [deg/s]", lo_open=True)

    def to_segment(self):
        from insbench.truth import trajectory
        return trajectory.TurnBy(self.angle_deg * u.DEG, self.rate_dps * u.DPS)


class SwingSegment(Model):
    """Heading swing of +-amplitude about the base course, optionally drifting at drift_dps."""
    type: Literal["swing"] = Field(description="swing the heading about the base course")
    amplitude_deg: float = bounded_field(0.0, 180.0, "swing amplitude [deg]", lo_open=True)
    period_h: DURATION_H
    duration_h: DURATION_H
    wave: Literal["triangle", "sine"] = Field("triangle", description="the heading's wave form: "
                                              "triangle (constant-rate legs) or sine")
    drift_dps: TURN_RATE_DPS = 0.0

    @property
    def peak_rate_dps(self):
        """Fastest heading rate of the swing [deg/s]."""
        k = 4.0 if self.wave == "triangle" else 2.0 * math.pi
        return k * self.amplitude_deg / (self.period_h * 3600.0) + abs(self.drift_dps)

    def to_segment(self):
        from insbench.truth import trajectory
        return trajectory.Swing(self.amplitude_deg * u.DEG, self.period_h * u.HOUR,
                                self.duration_h * u.HOUR, wave=self.wave,
                                drift_rate=self.drift_dps * u.DPS)

    @model_validator(mode="after")
    def _rate(self):
        if self.peak_rate_dps > MAX_RATE_DPS:
            raise ValueError(f"swing turns at up to {self.peak_rate_dps:.3g} deg/s, more than "
                             f"{MAX_RATE_DPS:g} deg/s (a longer period_h or a smaller amplitude_deg)")
        return self


class RepeatSegment(Model):
    type: Literal["repeat"] = Field(description="repeat the segments count times")
    count: Annotated[int, Field(ge=1, le=100_000, description="repetitions")]
    segments: list["Segment"] = Field(description="the heading segments repeated")

    def to_segment(self):
        from insbench.truth import trajectory
        return trajectory.Repeat(tuple(s.to_segment() for s in self.segments), self.count)


Segment = Annotated[Union[HoldSegment, TurnSegment, TurnBySegment, SwingSegment, RepeatSegment], Field(discriminator="type")]
RepeatSegment.model_rebuild()


class AccelerateSegment(Model):
    """Change the speed over ground linearly to speed_kn over duration_h (speed segments only)."""
    type: Literal["accelerate"] = Field(description="change speed linearly to speed_kn over duration_h")
    speed_kn: float = bounded_field(0.0, MAX_SPEED_KN, "speed over ground at the end [kn]")
    duration_h: DURATION_H

    def to_segment(self):
        from insbench.truth import trajectory
        return trajectory.Accelerate(self.speed_kn * u.KNOT, self.duration_h * u.HOUR)


SpeedSegment = Annotated[Union[HoldSegment, AccelerateSegment], Field(discriminator="type")]


def _pieces(segments):
    """Pieces the segments expand to (repeats multiplied out, swing legs counted), computed
    without expanding them."""
    n = 0
    for s in segments:
        if isinstance(s, RepeatSegment):
            n += s.count * _pieces(s.segments)
        elif isinstance(s, SwingSegment) and s.wave == "triangle":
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
        if isinstance(s, RepeatSegment):
            rates.append(_peak_rate_dps(s.segments))
        elif isinstance(s, TurnSegment):
            rates.append(abs(s.rate_dps))
        elif isinstance(s, TurnBySegment):
            rates.append(s.rate_dps)
        elif isinstance(s, SwingSegment):
            rates.append(s.peak_rate_dps)
    return max(rates)


class SineTerm(Model):
    amplitude: float = bounded_field(0.0, 1.0e3, "amplitude: deg for roll and pitch, m for heave")
    period_s: float = bounded_field(0.0, 3600.0, "period [s], at least "
                     f"{MIN_SAMPLES_PER_PERIOD} IMU samples", lo_open=True)
    phase_deg: ANGLE_DEG = 0.0

    def to_sinusoid(self, unit):
        """The library's Sinusoid, the amplitude times ``unit`` (u.DEG for angles, 1 for m)."""
        from insbench.truth import trajectory
        return trajectory.Sinusoid(self.amplitude * unit, self.period_s, self.phase_deg * u.DEG)


def _sines(description):
    return Field([], max_length=MAX_SINES, description=description)


class SeaStateSection(Model):
    roll_deg: list[SineTerm] = _sines(f"roll sinusoids; amplitudes sum to at most {MAX_ROLL_DEG:g} deg")
    pitch_deg: list[SineTerm] = _sines(f"pitch sinusoids; amplitudes sum to at most {MAX_PITCH_DEG:g} deg")
    heave_m: list[SineTerm] = _sines(f"heave sinusoids; amplitudes sum to at most {MAX_HEAVE_M:g} m")

    def to_sea_state(self):
        from insbench.truth import trajectory
        return trajectory.SeaState(roll=tuple(s.to_sinusoid(u.DEG) for s in self.roll_deg),
                                   pitch=tuple(s.to_sinusoid(u.DEG) for s in self.pitch_deg),
                                   heave=tuple(s.to_sinusoid(1.0) for s in self.heave_m))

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


class Motion(Model):
    """The ship's motion: initial heading and speed, held through the alignment; then the
    heading segments and the speed segments, both starting when navigation starts; the sea
    state throughout."""
    heading_deg: ANGLE_DEG = 0.0
    speed_kn: float = bounded_field(0.0, MAX_SPEED_KN, "speed over ground [kn], held while aligning",
                             default=0.0)
    heading_segments: list[Segment] = Field([], description="heading profile from the start of "
                                            "navigation: hold, turn, turn_by, swing, repeat")
    speed_segments: list[SpeedSegment] = Field([], description="speed profile from the start of "
                                               "navigation: hold, accelerate")
    sea_state: SeaStateSection = Field(SeaStateSection(), description="roll, pitch and heave "
                                       "sinusoids about the ship's course")

    @model_validator(mode="after")
    def _bounded(self):
        n = _pieces(self.heading_segments)
        if n > MAX_PIECES:
            raise ValueError(f"heading_segments expand to more than {MAX_PIECES} pieces "
                             f"(repeats multiplied out)")
        if len(self.speed_segments) > MAX_PIECES:
            raise ValueError(f"speed_segments: more than {MAX_PIECES} segments")
        v = self.speed_kn
        for i, s in enumerate(self.speed_segments):
            if isinstance(s, AccelerateSegment):
                a = abs(s.speed_kn - v) * u.KNOT / (s.duration_h * u.HOUR)
                if a > MAX_SHIP_ACCEL:
                    raise ValueError(f"speed_segments.{i}: {v:g} kn to {s.speed_kn:g} kn in "
                                     f"{s.duration_h:g} h accelerates at {a:.3g} m/s^2, more than "
                                     f"{MAX_SHIP_ACCEL:g} m/s^2 (a longer duration_h)")
                v = s.speed_kn
        return self

    @property
    def moves(self):
        """Whether the ship ever has a speed over ground."""
        return self.speed_kn > 0.0 or any(isinstance(s, AccelerateSegment) and s.speed_kn > 0.0
                                          for s in self.speed_segments)

    @property
    def peak_speed_kn(self):
        """Fastest speed over ground of the ship [kn]."""
        return max([self.speed_kn] + [s.speed_kn for s in self.speed_segments
                                      if isinstance(s, AccelerateSegment)])

    @property
    def peak_rate_dps(self):
        """Fastest rotation of the ship [deg/s]: heading, roll or pitch."""
        return max(_peak_rate_dps(self.heading_segments), SeaStateSection.peak_rate(self.sea_state.roll_deg),
                   SeaStateSection.peak_rate(self.sea_state.pitch_deg))


# ------------------------------------------------------------------ errors

_GYRO = bounded(0.0, MAX_GYRO_BIAS_DPH, "per-axis 1-sigma [deg/h]")
_ACCEL = bounded(0.0, MAX_ACCEL_UG, "per-axis 1-sigma [ug]")
_TAU = bounded(*GM_TAU_S, "Gauss-Markov correlation time [s]")
_SF = bounded(0.0, MAX_SF_PPM, "scale factor [ppm]")
_MA = bounded(0.0, MAX_MISALIGNMENT_ARCSEC, "misalignment [arcsec]")


class ErrorTerms(Model):
    """Per-axis 1-sigma values in the field's units (the same on every axis)."""
    gyro_bias_dph: _GYRO = 0.0
    arw_dpsh: float = bounded_field(0.0, MAX_ARW_DPSH, "angle random walk [deg/sqrt(h)]", default=0.0)
    gyro_gm_dph: _GYRO = 0.0
    gyro_gm_tau_s: _TAU = 3600.0
    gyro_sf_ppm: _SF = 0.0
    gyro_misalignment_arcsec: _MA = 0.0
    accel_bias_ug: _ACCEL = 0.0
    vrw_ug_rthz: float = bounded_field(0.0, MAX_ACCEL_UG, "velocity random walk [ug/sqrt(Hz)]",
                                default=0.0)
    accel_gm_ug: _ACCEL = 0.0
    accel_gm_tau_s: _TAU = 3600.0
    accel_sf_ppm: _SF = 0.0
    accel_misalignment_arcsec: _MA = 0.0


PRESETS = {
    #: the paper's section 4: 30 ug, 0.0011 deg/h, 0.0011 deg/sqrt(h)
    "paper_section4": ErrorTerms(gyro_bias_dph=0.0011, arw_dpsh=0.0011, accel_bias_ug=30.0),
}


class Errors(Model):
    """``set``: "section4" uses the ``section4`` terms (or the preset); "all" adds the terms
    given in ``additional`` (scale factors, misalignments, ...)."""
    set: Literal["section4", "all"] = Field("section4", description="section4: the section-4 terms alone; all: with the additional terms")
    preset: Optional[Literal["paper_section4"]] = Field(None, description="named section-4 terms (paper_section4: 30 ug, 0.0011 deg/h, 0.0011 deg/sqrt(h)); or give section4")
    section4: Optional[ErrorTerms] = Field(None, description="the section-4 error terms; or give preset")
    additional: ErrorTerms = Field(ErrorTerms(), description="terms added for set: all (scale factors, misalignments, ...)")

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

class Alignment(Model):
    method: Literal["analytic", "inertial"] = Field("analytic", description="coarse alignment: analytic (levelling and gyrocompassing at rest) or inertial (inertial-frame, on a moving ship)")
    duration_h: float = bounded_field(0.0, MAX_ALIGN_H, "alignment duration [h]", True, 1.0)
    coarse_s: float = bounded_field(0.0, MAX_ALIGN_H * 3600, "coarse window [s]", True, 300.0)
    interval_s: float = bounded_field(0.0, 600.0, "fine-alignment update interval [s]", True, 1.0)
    velocity_sigma_mps: float = bounded_field(*VELOCITY_SIGMA_MPS, "reference velocity noise [m/s]",
                                       default=0.01)
    position_sigma_m: float = bounded_field(0.0, POSITION_SIGMA_M[1], "reference position noise [m] (0: "
                             f"none; else at least {POSITION_SIGMA_M[0]:g} m)", default=0.0)
    feedback_biases: bool = Field(False, description="feed the estimated biases back into the IMU compensation at the end of the alignment")
    filter_states: list[Literal["b_g", "gm_g", "sf_g", "ma_g", "b_a", "gm_a", "sf_a", "ma_a"]] = Field(
        ["b_g"], description="sensor-error states the fine filter estimates besides the navigation errors")
    #: added to every run's coarse heading: a gross initial heading error for a filter study
    #: (the fine filter is told of it: its initial heading variance grows by its square)
    heading_offset_deg: float = bounded_field(-180.0, 180.0, "heading offset after the coarse "
                                       "alignment [deg]", default=0.0)

    @model_validator(mode="after")
    def _coarse_inside(self):
        if self.coarse_s >= self.duration_h * 3600.0:
            raise ValueError(f"coarse_s = {self.coarse_s:g} s must be shorter than duration_h = "
                             f"{self.duration_h:g} h")
        if 0.0 < self.position_sigma_m < POSITION_SIGMA_M[0]:
            raise ValueError(f"position_sigma_m = {self.position_sigma_m:g} m: give 0 (no position "
                             f"aiding) or at least {POSITION_SIGMA_M[0]:g} m")
        return self


#: the built-in filters a scenario names (``runs.filter_choice``); any other filter is
#: "module:Class" (a dotted module importable from the working directory) or
#: "path/to/file.py:Class" (relative to the working directory)
BUILT_IN_FILTERS = ("eskf", "eskf_truth", "ekf")
#: how the choices read in a message or a help line
FILTER_CHOICES = ", ".join(BUILT_IN_FILTERS) + ", module:Class or file.py:Class"


class FilterSection(Model):
    """The navigation filter of the whole run (fine alignment, then aided navigation) and its
    tuning against the truth: ``type`` one of ``BUILT_IN_FILTERS`` ("eskf": the closed-loop
    error-state filter linearised at its own estimate, on the compiled path; "eskf_truth":
    the same filter with its model along the truth, the linear covariance's reference;
    "ekf": the total-state EKF) or a user's class
    by "module:Class" / "file.py:Class" (an ``estimation.filters.NavigationFilter``); the
    filter's process noise Q_d and measurement noise R are the truth's times the scales.
    The states it estimates are ``alignment.filter_states``.  ``time_limit_s``: a driven
    filter's call that takes longer stops the run (``runs.filter_contract``; no number
    depends on it, so it is not part of the scenario's identity)."""
    type: Annotated[str, Field(pattern=r"^(" + "|".join(BUILT_IN_FILTERS)
                               + r"|[A-Za-z0-9_./-]+:[A-Za-z_][A-Za-z0-9_]*)$",
                               max_length=300)] = Field("eskf", description=FILTER_CHOICES)
    process_noise_scale: float = bounded_field(0.0, 1e6, "the filter's Q_d / the truth's", True, 1.0)
    measurement_noise_scale: float = bounded_field(0.0, 1e6, "the filter's R / the truth's", True, 1.0)
    time_limit_s: float = bounded_field(0.0, 3600.0, "the longest one call of a driven filter "
                                        "(update, predict, ...) may take [s]", True, 10.0)


class TurntableSection(Model):
    """The IMU on a turntable (rotation modulation), stopped at its zero position for the
    coarse alignment (levelling and gyrocompassing take fixed biases) and turning from the
    start of the fine alignment on, so that the fine filter's heading and tilt see the
    biases modulated, as a rotating INS aligns.  ``scheme``: "continuous" (one way
    at ``rate_dps``, signed), "alternating" (forth and back through ``angle_deg`` at
    ``rate_dps``) or "indexed" (stops at ``positions`` or ``positions_deg`` for ``dwell_s``
    each, slewing at ``slew_rate_dps``).  Single axis: about the ship's down axis;
    ``positions: dual_8pos | dual_16pos`` or pairs in ``positions_deg``: outer (down) and
    inner (forward) axes (``truth.turntable``), one axis at a time.  Every start and stop
    ramps the rate as w (1 - cos(pi t / T)) / 2 with the acceleration peaking at
    ``accel_dps2`` (a rate step would cost the strapdown's coning and sculling algorithms a
    false velocity at each event).  The covariance analyses (covariance, budget, spec,
    scan) and the Monte-Carlo use it (the truth's increments are the IMU's).  ``attitude``:
    the INS reports the ship's attitude (default: the IMU's turned back by the angles its
    encoders read, with their bias and noise) or the IMU's own; the navigation errors and
    the alignment's attitude errors are the IMU's either way."""
    scheme: Literal["continuous", "alternating", "indexed"] = Field(description="continuous, alternating or indexed")
    rate_dps: float = bounded_field(-MAX_RATE_DPS, MAX_RATE_DPS, "table rate [deg/s] (continuous: "
                             "signed; alternating: its magnitude)", default=0.0)
    angle_deg: float = bounded_field(0.0, 3600.0, "alternating: the angle of each leg [deg]", True, 360.0)
    positions: Optional[Literal["4pos", "dual_8pos", "dual_16pos"]] = Field(
        None, description="indexed: a named sequence (4pos: 0, 180, 90, 270 deg; dual_8pos, "
                          "dual_16pos: outer and inner axes)")
    positions_deg: Optional[list[Union[float, Annotated[list[float], Field(min_length=2, max_length=2)]]]] = Field(
        None, min_length=2, max_length=64, description="indexed: the stops [deg], angles (single "
        "axis) or (outer, inner) pairs (dual axis)")
    dwell_s: float = bounded_field(0.0, 86_400.0, "indexed: dwell at each stop [s]", default=300.0)
    slew_rate_dps: float = bounded_field(0.0, MAX_RATE_DPS, "indexed: slew rate of each axis [deg/s]",
                                  True, 10.0)
    accel_dps2: float = bounded_field(0.0, 1000.0, "peak angular acceleration of every start and stop "
                               "[deg/s^2]", True, 10.0)
    attitude: Literal["ship", "imu"] = Field(
        "ship", description="the attitude the INS reports: ship (the IMU's turned back by the "
        "encoders' angles) or imu (the IMU's own)")
    encoder_bias_arcsec: float = bounded_field(0.0, 3600.0, "each table encoder's bias, 1 sigma, one "
                                        "draw per run [arcsec]", default=0.0)
    encoder_noise_arcsec: float = bounded_field(0.0, 3600.0, "each table encoder's white noise per "
                                         "reading, 1 sigma [arcsec]", default=0.0)

    @model_validator(mode="after")
    def _complete(self):
        if self.scheme in ("continuous", "alternating") and self.rate_dps == 0.0:
            raise ValueError(f"a {self.scheme} rotation needs rate_dps")
        if self.scheme == "alternating" and self.rate_dps < 0.0:
            raise ValueError("alternating: rate_dps is a magnitude (> 0)")
        if self.scheme == "indexed":
            if (self.positions is None) == (self.positions_deg is None):
                raise ValueError("indexed: give positions or positions_deg, one of them")
            if self.positions_deg is not None and len({isinstance(p, list) for p in self.positions_deg}) > 1:
                raise ValueError("positions_deg: all angles (single axis) or all pairs (dual axis)")
            for i, p in enumerate(self.positions_deg or ()):
                for a in (p if isinstance(p, list) else [p]):
                    if not abs(a) <= MAX_TABLE_ANGLE_DEG:
                        raise ValueError(f"positions_deg.{i}: {a:g} deg is not a stop within one "
                                         f"turn (|angle| <= {MAX_TABLE_ANGLE_DEG:g} deg)")
        s = self.schedule(0.0)
        mean = s.period / len(s.pieces.t0)
        if mean < MIN_TABLE_PIECE_S:
            raise ValueError(f"the {self.scheme} sequence changes its motion every {mean:.3g} s on "
                             f"average (at least {MIN_TABLE_PIECE_S:g} s: longer legs or "
                             f"dwells)")
        return self

    @property
    def peak_rate_dps(self):
        return abs(self.rate_dps) if self.scheme != "indexed" else self.slew_rate_dps

    def readout(self):
        """The ``truth.turntable.Readout``: the attitude reported and the encoders (SI)."""
        from insbench.truth import turntable as tt
        return tt.Readout(self.attitude == "ship", self.encoder_bias_arcsec * u.ARCSEC,
                          self.encoder_noise_arcsec * u.ARCSEC)

    def schedule(self, start):
        """The ``truth.turntable.Schedule``, turning from ``start`` [s]."""
        from insbench.truth import turntable as tt
        accel = self.accel_dps2 * u.DEG
        if self.scheme == "continuous":
            s = tt.continuous(self.rate_dps * u.DEG, accel)
        elif self.scheme == "alternating":
            s = tt.alternating(self.rate_dps * u.DEG, self.angle_deg * u.DEG, accel)
        else:
            named = {"4pos": tt.FOUR_POSITION, "dual_8pos": tt.dual_axis_positions(8),
                     "dual_16pos": tt.dual_axis_positions(16)}
            p = named[self.positions] if self.positions else [
                [x * u.DEG for x in q] if isinstance(q, list) else q * u.DEG for q in self.positions_deg]
            s = tt.indexed(p, self.dwell_s, self.slew_rate_dps * u.DEG, accel)
        return s.starting_at(start)


class Navigation(Model):
    duration_h: DURATION_H = 24.0
    #: the vertical channel: "hold" (marine: height held at the reference, v_D = 0), "damped"
    #: (a critically damped loop to the reference height, time constant vertical_tau_s) or
    #: "free" (pure inertial, unstable: only for short runs)
    vertical_channel: Literal["hold", "damped", "free"] = Field(
        "hold", description="hold (height held, v_D = 0), damped (a loop to the reference height) or free")
    vertical_tau_s: float = bounded_field(*VERTICAL_TAU_S, "damped vertical loop time constant [s]",
                                   default=100.0)


class Analysis(Model):
    covariance_step_s: float = bounded_field(0.1, 3600.0, "covariance analysis step [s]", default=10.0)
    runs: Annotated[int, Field(ge=0, le=100_000)] = Field(100, description="Monte-Carlo runs (0: covariance only)")
    seed: Annotated[int, Field(ge=0, le=MAX_SEED)] = Field(0, description="the study's seed: run i "
                                                            "depends on it and i only")
    workers: Optional[Annotated[int, Field(ge=1, le=MAX_WORKERS)]] = Field(
        None, description="local worker processes (default: every core)")
    scheduler: Optional[Annotated[str, Field(pattern=r"^(tcp|tls)://[A-Za-z0-9_.\[\]:-]+$",
                                             max_length=300)]] = Field(
        None, description="a dask.distributed scheduler address (tcp://host:port) instead of local processes")
    batch_runs: Optional[Annotated[int, Field(ge=1, le=1024)]] = Field(
        None, description="runs per batch file (default: runs / workers, at most 64)")
    percentiles: list[PERCENT] = Field([5.0, 50.0, 95.0], max_length=20,
                                       description="percentiles of the envelopes over runs [%]")

    @model_validator(mode="after")
    def _distinct_percentiles(self):
        names = [f"p{p:g}" for p in self.percentiles]  # the envelopes' columns (runs.summary)
        for i, n in enumerate(names):
            if n in names[:i]:
                raise ValueError(f"percentiles.{i}: {self.percentiles[i]!r} is the column {n} again "
                                 f"(percentiles {self.percentiles[names.index(n)]!r} and "
                                 f"{self.percentiles[i]!r} print alike); give distinct values")
        return self


class Outputs(Model):
    #: default: results/<scenario name>; no control characters
    dir: Optional[Annotated[str, Field(pattern=r"^[^\x00-\x1f\x7f]+$", max_length=1024)]] = Field(
        None, description="results folder (default: results/<name>)")
    recording: bool = Field(True, description="write recording.rrd (Rerun)")
    decimation_s: float = bounded_field(0.0, 86_400.0, "decimation of the stored histories [s]",
                                 lo_open=True, default=60.0)


class Scenario(Model):
    #: a safe identifier: the default output directory is results/<name>
    name: Annotated[str, Field(pattern=r"^[A-Za-z0-9_][A-Za-z0-9_.-]*$", max_length=100)] = Field(
        description="a safe identifier: the default output folder is results/<name>")
    description: Annotated[str, Field(max_length=10_000)] = Field("", description="free text")
    site: Site = Field(description="where the ship starts (latitude, longitude, height)")
    imu: Imu = Field(Imu(), description="IMU sample rate and the navigation output interval")
    motion: Motion = Field(Motion(), description="the ship's heading, speed and sea state")
    errors: Errors = Field(description="the IMU error specification")
    alignment: Alignment = Field(Alignment(), description="coarse and fine alignment")
    navigation: Navigation = Field(Navigation(), description="duration and vertical channel")
    aiding: Optional[Aiding] = Field(None, description="aids of the navigation phase (none: free inertial)")
    turntable: Optional[TurntableSection] = Field(None, description="the IMU on a turntable (rotation "
                                                  "modulation), turning from the fine alignment on")
    filter: Optional[FilterSection] = Field(None, description="the navigation filter and its tuning")
    gravity: Optional[GravitySection] = Field(None, description="the true gravity field along the track "
                                              "(deflection of the vertical, anomaly) and the INS's "
                                              "model of it (none: normal gravity is the truth)")
    analysis: Analysis = Field(Analysis(), description="covariance step, Monte-Carlo runs, seed, workers")
    outputs: Outputs = Field(Outputs(), description="results folder, recording, decimation")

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
        if self.aiding is not None:
            step = self.aiding.interval_s
            checks += [("aiding.interval_s", step, dt, "IMU samples"),
                       ("imu.output_interval_s", self.imu.output_interval_s, step, "aiding intervals"),
                       ("navigation.duration_h", self.navigation.duration_h * 3600.0, step,
                        "aiding intervals"),
                       ]
            for name, aid in self.aiding.present().items():
                checks += [(f"the interval 1 / aiding.{name}.rate_hz", 1.0 / aid.rate_hz, step,
                            "aiding intervals"),
                           ("alignment.duration_h", self.alignment.duration_h * 3600.0,
                            1.0 / aid.rate_hz, f"aiding.{name} intervals")]
                late = aid.outages.beyond(self.navigation.duration_h)
                if late:
                    raise ValueError(f"aiding.{name}.outages.{late}; shorten or drop it")
        for name, x, unit, what in checks:
            whole(x, unit, name, f"{what} ({unit:g} s)")
        sea = self.motion.sea_state
        for axis in ("roll_deg", "pitch_deg", "heave_m"):
            for i, s in enumerate(getattr(sea, axis)):
                if s.period_s < MIN_SAMPLES_PER_PERIOD * dt:
                    raise ValueError(f"motion.sea_state.{axis}.{i}.period_s = {s.period_s:g} s is "
                                     f"shorter than {MIN_SAMPLES_PER_PERIOD} IMU samples "
                                     f"({MIN_SAMPLES_PER_PERIOD * dt:g} s): aliased")
        # the IMU turns with the ship and on its table: both rates add (at most)
        peak = self.motion.peak_rate_dps + (self.turntable.peak_rate_dps if self.turntable else 0.0)
        rot = peak * u.DPS * dt
        if rot > MAX_ROTATION_PER_SAMPLE:
            raise ValueError(f"the IMU turns by up to {rot:.3g} rad per IMU sample (ship and table), more "
                             f"than {MAX_ROTATION_PER_SAMPLE:g} rad (raise imu.rate_hz to at least "
                             f"{math.ceil(peak * u.DPS / MAX_ROTATION_PER_SAMPLE):d} Hz)")
        if peak > MAX_RATE_DPS:
            raise ValueError(f"the IMU turns at up to {peak:.3g} deg/s (ship and table), more than "
                             f"{MAX_RATE_DPS:g} deg/s")
        if self.turntable is not None and self.aiding is not None:
            raise ValueError("turntable with aiding: not implemented yet (the aided covariance "
                             "does not take the table); drop one")
        return self

    # -------------------------------------------------------------- to the library

    def profile(self):
        """The MotionProfile, alignment phase in front (see the module docstring)."""
        from insbench.truth.motions import after_alignment
        from insbench.truth.trajectory import MotionProfile
        m = self.motion
        prof = MotionProfile(
            lat=self.site.lat_deg * u.DEG, lon=self.site.lon_deg * u.DEG, height=self.site.height_m,
            heading=m.heading_deg * u.DEG, speed=m.speed_kn * u.KNOT,
            heading_segments=tuple(s.to_segment() for s in m.heading_segments),
            speed_segments=tuple(s.to_segment() for s in m.speed_segments),
            sea=m.sea_state.to_sea_state())
        return after_alignment(prof, self.alignment.duration_h * u.HOUR)

    def trajectory(self):
        from insbench.truth.trajectory import Trajectory
        return Trajectory(self.profile())

    def imu_spec(self):
        """The ``sensors.imu_errors.ImuSpec``: the IMU's errors and the gravity field's
        residual (``gravity``)."""
        from dataclasses import replace
        from insbench.sensors.imu_errors import ImuSpec
        spec = ImuSpec.from_field_units(**self.errors.terms().model_dump())
        if self.gravity is None:
            return spec
        return replace(spec, gravity=self.gravity.field(self.site.lat_deg * u.DEG))

    def alignment_config(self):
        from insbench.estimation.alignment import AlignmentConfig
        a = self.alignment
        return AlignmentConfig(duration=a.duration_h * u.HOUR, coarse=a.coarse_s,
                               interval=a.interval_s, velocity_sigma=a.velocity_sigma_mps,
                               position_sigma=a.position_sigma_m, method=a.method,
                               feedback_biases=a.feedback_biases,
                               filter_states=tuple(a.filter_states),
                               heading_offset=a.heading_offset_deg * u.DEG)

    def timing(self):
        """The run's ``insbench.timing.Timing`` (IMU interval, output, alignment, decimation)."""
        a = self.alignment
        return Timing.from_seconds(self.dt, self.imu.output_interval_s, a.coarse_s, a.interval_s,
                                   a.duration_h * u.HOUR, self.navigate_s, self.outputs.decimation_s)

    def table_schedule(self):
        """The turntable's ``truth.turntable.Schedule`` on the trajectory's time (turning from
        the end of the coarse alignment, ``TurntableSection``), or None."""
        if self.turntable is None:
            return None
        return self.turntable.schedule(self.alignment.coarse_s)

    def tuning(self):
        """The filter's ``estimation.filters.Tuning``."""
        from insbench.estimation.filters import Tuning
        f = self.filter or FilterSection()
        return Tuning(f.process_noise_scale, f.measurement_noise_scale)

    @property
    def filter_time_limit_s(self):
        """[s] the longest one call of a driven filter may take (``filter.time_limit_s``:
        ``runs.filter_contract``)."""
        return (self.filter or FilterSection()).time_limit_s

    @property
    def filter_name(self):
        """The filter's name as the scenario gives it ("eskf" by default)."""
        return (self.filter or FilterSection()).type

    def vertical(self):
        """The ``ins.strapdown.VerticalChannel`` of ``navigation``."""
        from insbench.ins.strapdown import VerticalChannel
        return VerticalChannel.named(self.navigation.vertical_channel, self.navigation.vertical_tau_s)

    @property
    def dt(self):
        return 1.0 / self.imu.rate_hz

    @property
    def navigate_s(self):
        return self.navigation.duration_h * u.HOUR

    def canonical_json(self):
        return json.dumps(self.model_dump(mode="json"), sort_keys=True, separators=(",", ":"))

    def _digest(self, leave_out):
        d = self.model_dump(mode="json")
        for section, defaults in ADDED_DEFAULTS.items():
            part = d[section] if section else d
            if part is None:  # an optional section not given
                continue
            for k, v in defaults.items():
                if k in part and part[k] == v:
                    del part[k]
        for section, keys in leave_out.items():
            part = d.get(section) if section else d
            for k in keys if part is not None else ():
                part.pop(k, None)
        if self.gravity is not None and self.gravity.files():  # the grids' content is the field
            d["gravity_files_sha256"] = self.gravity.file_digests()
        text = json.dumps(d, sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()

    def sha256(self):
        """Identity of the scenario's results: its content without formatting, comments, or the
        settings that only say where and how fast to compute (workers, scheduler, ...).  The
        one sha256 insbench shows, always in full (``validate``, ``run``, ``scenario.sha256``
        of a results folder, the recording's description), of the scenario as run: a
        command-line ``--runs`` or ``--seed`` makes another scenario, and ``run`` says so."""
        return self._digest(NOT_IDENTITY)

    def run_identity(self):
        """Identity of each run's numbers: the sha256 without the settings that change no
        run (the description, the number of runs, the percentiles summarised)."""
        return self._digest(NOT_RUN_IDENTITY)

    def with_navigation(self, hours):
        """The scenario navigating for ``hours`` instead, every aid's outages that would start
        after that end left out (``OutagesSection.within``; a shortened study keeps the
        outages it still holds), validated."""
        d = self.model_dump(mode="json")
        d["navigation"]["duration_h"] = hours
        for section in (d.get("aiding") or {}).values():
            if isinstance(section, dict) and "outages" in section:
                section["outages"] = OutagesSection.model_validate(
                    section["outages"]).within(hours).model_dump()
        return Scenario.model_validate(d)

    def with_analysis(self, **changes):
        return self.model_copy(update={"analysis": self.analysis.model_copy(update=changes)})

    def with_errors_set(self, which):
        return self.model_copy(update={"errors": self.errors.model_copy(update={"set": which})})


def json_schema():
    return Scenario.model_json_schema()
