"""Scenario files: YAML read with ``yaml.safe_load``, validated by immutable pydantic models.

A scenario names the site, the IMU rate and output interval, the ship's motion, the
IMU error specification, the alignment, the navigation duration, the analysis
(covariance step, Monte-Carlo runs, seed, workers or dask scheduler) and the outputs.
Units are in the key names (``lat_deg``, ``rate_hz``, ``bias_dph``, ``speed_kn``,
``duration_h`` ...); this module converts them to SI (through ``insbench.units``) and
builds the library objects (:meth:`Scenario.trajectory`, :meth:`Scenario.imu_spec`,
:meth:`Scenario.alignment_config`).

Motion timeline: t = 0 starts the alignment, during which the ship holds its initial
heading and speed; the heading segments start when navigation starts.

Bad input raises :class:`ScenarioError` with one line: the file, the field path,
what was expected and what was found.  ``insbench validate`` and every command that
reads a scenario print that line and exit with status 2.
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
#: beyond this latitude, where 1/cos L exceeds 57 and the longitude rate is ill-conditioned
MAX_LAT_DEG = 89.0
POS = Annotated[float, Field(gt=0, allow_inf_nan=False)]
NONNEG = Annotated[float, Field(ge=0, allow_inf_nan=False)]
FINITE = Annotated[float, Field(allow_inf_nan=False)]


#: settings that change no number (where and how fast to compute): left out of the identity
NOT_IDENTITY = {"analysis": ("workers", "scheduler", "batch_runs"), "outputs": ("dir", "recording")}


class ScenarioError(ValueError):
    """A scenario file that cannot be used; the message is one line."""


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


# ------------------------------------------------------------------ site, IMU

class Site(_Model):
    lat_deg: Annotated[float, Field(ge=-MAX_LAT_DEG, le=MAX_LAT_DEG, allow_inf_nan=False)]
    lon_deg: Annotated[float, Field(ge=-180.0, le=360.0, allow_inf_nan=False)] = 0.0
    height_m: Annotated[float, Field(ge=-500.0, le=10_000.0, allow_inf_nan=False)] = 0.0


class Imu(_Model):
    rate_hz: Annotated[float, Field(gt=0, le=10_000, allow_inf_nan=False)] = 100.0
    output_interval_s: POS = 60.0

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
    duration_h: POS


class Turn(_Model):
    """Constant-rate turn; positive rate turns clockwise seen from above (to starboard)."""
    type: Literal["turn"]
    rate_dph: FINITE
    duration_h: POS


class TurnBy(_Model):
    """Turn by angle_deg (positive: clockwise) at rate_dps [deg/s]."""
    type: Literal["turn_by"]
    angle_deg: FINITE
    rate_dps: POS


class Swing(_Model):
    """Heading swing of +-amplitude about the base course, optionally drifting at drift_dph."""
    type: Literal["swing"]
    amplitude_deg: POS
    period_h: POS
    duration_h: POS
    wave: Literal["triangle", "sine"] = "triangle"
    drift_dph: FINITE = 0.0


class Repeat(_Model):
    type: Literal["repeat"]
    count: Annotated[int, Field(ge=1, le=100_000)]
    segments: list["Segment"]


Segment = Annotated[Union[Hold, Turn, TurnBy, Swing, Repeat], Field(discriminator="type")]
Repeat.model_rebuild()


class Sine(_Model):
    amplitude: NONNEG  # deg for roll and pitch, m for heave
    period_s: POS
    phase_deg: FINITE = 0.0


class SeaState(_Model):
    roll_deg: list[Sine] = []
    pitch_deg: list[Sine] = []
    heave_m: list[Sine] = []


class Motion(_Model):
    heading_deg: FINITE = 0.0
    speed_kn: Annotated[float, Field(ge=0, le=60, allow_inf_nan=False)] = 0.0
    heading_segments: list[Segment] = []
    sea_state: SeaState = SeaState()


# ------------------------------------------------------------------ errors

class ErrorTerms(_Model):
    """Per-axis 1-sigma values in the field's units (the same on every axis)."""
    gyro_bias_dph: NONNEG = 0.0
    arw_dpsh: NONNEG = 0.0
    gyro_gm_dph: NONNEG = 0.0
    gyro_gm_tau_s: POS = 3600.0
    gyro_sf_ppm: NONNEG = 0.0
    gyro_misalignment_arcsec: NONNEG = 0.0
    accel_bias_ug: NONNEG = 0.0
    vrw_ug_rthz: NONNEG = 0.0
    accel_gm_ug: NONNEG = 0.0
    accel_gm_tau_s: POS = 3600.0
    accel_sf_ppm: NONNEG = 0.0
    accel_misalignment_arcsec: NONNEG = 0.0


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
    duration_h: POS = 1.0
    coarse_s: POS = 300.0
    interval_s: POS = 1.0
    velocity_sigma_mps: POS = 0.01
    position_sigma_m: NONNEG = 0.0
    feedback_biases: bool = False
    filter_states: list[Literal["b_g", "gm_g", "sf_g", "ma_g", "b_a", "gm_a", "sf_a", "ma_a"]] = ["b_g"]

    @model_validator(mode="after")
    def _coarse_inside(self):
        if self.coarse_s >= self.duration_h * 3600.0:
            raise ValueError(f"coarse_s = {self.coarse_s:g} s must be shorter than duration_h = "
                             f"{self.duration_h:g} h")
        return self


class Navigation(_Model):
    duration_h: Annotated[float, Field(gt=0, le=24 * 30, allow_inf_nan=False)] = 24.0


class Analysis(_Model):
    covariance_step_s: POS = 10.0
    runs: Annotated[int, Field(ge=0, le=100_000)] = 100
    seed: Annotated[int, Field(ge=0)] = 0
    workers: Optional[Annotated[int, Field(ge=1, le=1024)]] = None
    scheduler: Optional[Annotated[str, Field(pattern=r"^(tcp|tls|inproc)://\S+$")]] = None
    batch_runs: Optional[Annotated[int, Field(ge=1, le=1024)]] = None  # default: runs/workers, <= 64
    percentiles: list[Annotated[float, Field(ge=0, le=100, allow_inf_nan=False)]] = [5.0, 50.0, 95.0]


class Outputs(_Model):
    dir: Optional[str] = None  # default: results/<scenario name>
    recording: bool = True
    decimation_s: POS = 60.0


class Scenario(_Model):
    name: Annotated[str, Field(pattern=r"^[A-Za-z0-9_.-]+$", max_length=100)]
    description: str = ""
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

    def sha256(self):
        """Identity of the scenario's results: its content without formatting, comments, or the
        settings that only say where and how fast to compute (workers, scheduler, ...)."""
        d = self.model_dump(mode="json")
        for section, keys in NOT_IDENTITY.items():
            for k in keys:
                d[section].pop(k, None)
        text = json.dumps(d, sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()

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


def load(path):
    """Read and validate a scenario file; raise ScenarioError (one line) on any problem."""
    p = Path(path)
    if not p.exists():
        raise ScenarioError(f"{path}: no such file")
    if not p.is_file():
        raise ScenarioError(f"{path}: is not a file (a directory?)")
    try:
        text = p.read_bytes().decode("utf-8")
    except UnicodeDecodeError as e:
        raise ScenarioError(f"{path}: not UTF-8 text (byte {e.start})") from None
    except OSError as e:
        raise ScenarioError(f"{path}: cannot read: {e.strerror}") from None
    return loads(text, path)


def loads(text, path="<string>"):
    try:
        data = yaml.safe_load(text)
    except yaml.MarkedYAMLError as e:
        mark = e.problem_mark
        where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark else ""
        raise ScenarioError(f"{path}: YAML error: {where}{e.problem or e}") from None
    except yaml.YAMLError as e:
        raise ScenarioError(f"{path}: YAML error: {str(e).splitlines()[0]}") from None
    if data is None:
        raise ScenarioError(f"{path}: empty file, expected a mapping with name, site, errors, ...")
    if not isinstance(data, dict):
        raise ScenarioError(f"{path}: (top level): expected a mapping, found a "
                            f"{type(data).__name__}")
    _reject_non_finite(data, path, [])
    try:
        return Scenario.model_validate(data)
    except ValidationError as e:
        raise ScenarioError(_one_line(path, e)) from None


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
