"""The scenario's ``aiding`` section: the built-in aids (GNSS position, speed log, DVL),
their outages and lever arms, and the sections of the aid plug-ins.

A plug-in's section is an ``AidSection`` subclass registered under its name
(``register_aid_section``, called by ``runs.aid_registry.register``); ``Aiding`` imports
the modules of ``aiding.plugins`` first, then validates each registered section with its own
class (its errors located under its key) and the rest as usual.
"""

import re
from typing import Annotated, Optional

from pydantic import Field, PrivateAttr, ValidationError, model_serializer, model_validator

from insbench import units as u
from insbench.scenario.fields import (AID_RATE_HZ, GM_TAU_S, MAX_CURRENT_KN, MAX_GNSS_SIGMA_M,
                                      MAX_LEVER_ARM_M, MAX_NAV_H, Model, bounded, bounded_field)


_LEVER = Annotated[list[Annotated[float, Field(ge=-MAX_LEVER_ARM_M, le=MAX_LEVER_ARM_M)]],
                   Field(min_length=3, max_length=3,
                         description=f"lever arm from the IMU [m], body axes (forward, right, down), "
                                     f"each within +-{MAX_LEVER_ARM_M:g} m")]


class OutagesSection(Model):
    """When an aid has nothing, in hours from the start of navigation (the end of the
    alignment), as the motion's segments count: windows [start, end), and a periodic gap of
    length_h every period_h from start_h (period_h 0: none)."""
    windows_h: list[Annotated[list[Annotated[float, Field(ge=0.0, le=MAX_NAV_H)]],
                              Field(min_length=2, max_length=2)]] = Field(
        [], max_length=1000, description="outage windows [start, end) [h] from the start of navigation")
    period_h: float = bounded_field(0.0, MAX_NAV_H, "period of the periodic gaps [h] (0: none)", default=0.0)
    length_h: float = bounded_field(0.0, MAX_NAV_H, "length of each periodic gap [h]", default=0.0)
    start_h: float = bounded_field(0.0, MAX_NAV_H, "start of the first periodic gap [h]", default=0.0)

    @model_validator(mode="after")
    def _ordered(self):
        for i, (a, b) in enumerate(self.windows_h):
            if not a < b:
                raise ValueError(f"windows_h.{i}: the start {a:g} h must come before the end {b:g} h")
        if self.period_h and not 0.0 < self.length_h < self.period_h:
            raise ValueError(f"length_h = {self.length_h:g} h must be inside the period "
                             f"({self.period_h:g} h)")
        return self

    def beyond(self, hours):
        """The first outage that starts after a navigation of ``hours`` ends, said as
        ``key: what`` (it would simulate nothing: a user who wrote it believes an outage was
        run), or None.  A window that starts inside the run and ends after it is the run's
        last part without the aid: kept."""
        for i, (a, _) in enumerate(self.windows_h):
            if a >= hours:
                return (f"windows_h.{i}: the outage starts at {a:g} h, when the run has ended "
                        f"(navigation.duration_h = {hours:g} h)")
        if self.period_h and self.start_h >= hours:
            return (f"start_h: the first periodic outage starts at {self.start_h:g} h, when the "
                    f"run has ended (navigation.duration_h = {hours:g} h)")
        return None

    def within(self, hours):
        """These outages for a navigation of ``hours``: those that start after its end left
        out (``Scenario.with_navigation``)."""
        periodic = {} if not self.period_h or self.start_h < hours else dict(
            period_h=0.0, length_h=0.0, start_h=0.0)
        return self.model_copy(update=dict(windows_h=[w for w in self.windows_h if w[0] < hours],
                                           **periodic))

    def to_outages(self, t_nav):
        """``sensors.aids.Outages`` with times [s] from t = 0; t_nav [s] the start of navigation."""
        from insbench.sensors.aids import Outages
        return Outages(windows=tuple((t_nav + a * u.HOUR, t_nav + b * u.HOUR) for a, b in self.windows_h),
                       period=self.period_h * u.HOUR, length=self.length_h * u.HOUR,
                       start=t_nav + self.start_h * u.HOUR)


_AID_RATE = bounded(*AID_RATE_HZ, "measurement rate [Hz]")


class GnssSection(Model):
    rate_hz: _AID_RATE = 1.0
    position_sigma_m: Annotated[list[Annotated[float, Field(ge=0.0, le=MAX_GNSS_SIGMA_M)]],
                                Field(min_length=3, max_length=3)] = Field(
        [1.5, 1.5, 3.0], description="white position noise (north, east, down) [m]")
    position_gm_sigma_m: Annotated[list[Annotated[float, Field(ge=0.0, le=MAX_GNSS_SIGMA_M)]],
                                   Field(min_length=3, max_length=3)] = Field(
        [0.0, 0.0, 0.0], description="Gauss-Markov position error (north, east, down) [m]")
    position_gm_tau_s: float = bounded_field(*GM_TAU_S, "Gauss-Markov correlation time [s]", default=300.0)
    lever_arm_m: _LEVER = [0.0, 0.0, 0.0]
    outlier_probability: float = bounded_field(0.0, 0.5, "probability of an outlier epoch", default=0.0)
    outlier_sigma_m: float = bounded_field(0.0, 1.0e4, "outlier sigma [m]", default=0.0)
    reported_sigma_scale: float = bounded_field(0.01, 100.0, "the sigma the receiver reports / the true "
                                         "sigma (1: honest)", default=1.0)
    outages: OutagesSection = Field(OutagesSection(), description="when the aid has nothing")

    @model_validator(mode="after")
    def _told_sigma(self):
        for i, axis in enumerate(("north", "east", "down")):
            if self.position_sigma_m[i] == 0.0 and self.position_gm_sigma_m[i] == 0.0:
                raise ValueError(f"position_sigma_m: the {axis} sigma is 0 with no Gauss-Markov "
                                 f"error: the filter is told R = sigma^2 and divides by it (give "
                                 f"a sigma > 0, 0.01 m for a nearly perfect fix)")
        return self

    def to_spec(self, t_nav):
        from insbench.sensors.aids import GnssSpec
        return GnssSpec(rate_hz=self.rate_hz, sigma_white=tuple(self.position_sigma_m),
                        sigma_gm=tuple(self.position_gm_sigma_m), tau_gm=self.position_gm_tau_s,
                        lever_arm=tuple(self.lever_arm_m), outlier_probability=self.outlier_probability,
                        outlier_sigma=self.outlier_sigma_m, reported_scale=self.reported_sigma_scale,
                        outages=self.outages.to_outages(t_nav))


class _VelocityAid(Model):
    """What the speed log and the DVL share: rate, lever arm, the sigma the filter is told
    and the outages (``sigma_mps``, the true noise, is each one's own)."""
    rate_hz: _AID_RATE = 1.0
    lever_arm_m: _LEVER = [0.0, 0.0, 0.0]
    filter_sigma_mps: Optional[float] = bounded_field(1.0e-4, 10.0, "the sigma the filter is told "
                                               "[m/s] (default: sigma_mps)", default=None)
    outages: OutagesSection = Field(OutagesSection(), description="when the aid has nothing")

    @model_validator(mode="after")
    def _told(self):
        if self.sigma_mps == 0.0 and self.filter_sigma_mps is None:
            raise ValueError("sigma_mps is 0: give filter_sigma_mps, the sigma the filter is told "
                             "(it must be > 0)")
        return self


class SpeedLogSection(_VelocityAid):
    """EM log: speed through water along the fore axis (the sea current is what it cannot see)."""
    sigma_mps: float = bounded_field(0.0, 10.0, "white noise [m/s]", default=0.05)
    bias_sigma_mps: float = bounded_field(0.0, 10.0, "bias, drawn once per run [m/s]", default=0.0)
    scale_factor_sigma_ppm: float = bounded_field(0.0, 1.0e5, "scale-factor error, drawn once per run "
                                           "[ppm]", default=0.0)
    current_kn: Annotated[list[Annotated[float, Field(ge=-MAX_CURRENT_KN, le=MAX_CURRENT_KN)]],
                          Field(min_length=2, max_length=2)] = Field(
        [0.0, 0.0], description="constant sea current (north, east) [kn], which the log cannot see")
    current_gm_sigma_kn: float = bounded_field(0.0, MAX_CURRENT_KN, "current Gauss-Markov sigma per "
                                        "axis [kn]", default=0.0)
    current_gm_tau_s: float = bounded_field(*GM_TAU_S, "current correlation time [s]", default=3600.0)

    def to_spec(self, t_nav):
        from insbench.sensors.aids import SpeedLogSpec
        return SpeedLogSpec(rate_hz=self.rate_hz, sigma=self.sigma_mps, bias_sigma=self.bias_sigma_mps,
                            scale_factor_sigma=self.scale_factor_sigma_ppm * u.PPM,
                            current=tuple(c * u.KNOT for c in self.current_kn),
                            current_gm_sigma=self.current_gm_sigma_kn * u.KNOT,
                            current_gm_tau=self.current_gm_tau_s, lever_arm=tuple(self.lever_arm_m),
                            outages=self.outages.to_outages(t_nav))


class DvlSection(_VelocityAid):
    """DVL bottom track: body-frame velocity over ground; outages are losses of bottom lock."""
    sigma_mps: float = bounded_field(0.0, 10.0, "white noise per axis [m/s]", default=0.01)
    scale_factor_sigma_ppm: float = bounded_field(0.0, 1.0e5, "scale-factor error, drawn once per run "
                                           "[ppm]", default=0.0)
    misalignment_sigma_deg: float = bounded_field(0.0, 10.0, "mounting misalignment per axis, drawn "
                                           "once per run [deg]", default=0.0)

    def to_spec(self, t_nav):
        from insbench.sensors.aids import DvlSpec
        return DvlSpec(rate_hz=self.rate_hz, sigma=self.sigma_mps,
                       scale_factor_sigma=self.scale_factor_sigma_ppm * u.PPM,
                       misalignment_sigma=self.misalignment_sigma_deg * u.DEG,
                       lever_arm=tuple(self.lever_arm_m), outages=self.outages.to_outages(t_nav))


class AidSection(Model):
    """The base of an aid plug-in's scenario section (``runs.aid_registry.register``): its
    rate and outages, as every aid has; ``to_spec(t_nav)`` gives the spec its simulator
    takes (SI units; t_nav [s] the start of navigation, for the outages)."""
    rate_hz: _AID_RATE = 1.0
    outages: OutagesSection = Field(OutagesSection(), description="when the aid has nothing")

    def to_spec(self, t_nav):
        raise NotImplementedError(f"{type(self).__name__}.to_spec")


#: the aid plug-ins' sections, by the name a scenario gives them under ``aiding``
#: (``register_aid_section``, called by ``runs.aid_registry.register``)
AID_SECTIONS = {}


def register_aid_section(name, section):
    """A plug-in aid's section class (an ``AidSection``) under ``aiding.<name>``."""
    if not (isinstance(section, type) and issubclass(section, AidSection)):
        raise TypeError(f"aid {name!r}: its section must be an insbench.scenario.aiding.AidSection")
    if name in Aiding.model_fields or name in AID_SECTIONS:
        raise ValueError(f"aid {name!r}: the name is taken")
    AID_SECTIONS[name] = section


#: a plug-in's module name or file path (``insbench.plugins``)
PLUGIN_PATTERN = r"^[A-Za-z0-9_./-]+$"
_PLUGIN = Annotated[str, Field(pattern=PLUGIN_PATTERN, max_length=300)]


class Aiding(Model):
    """The aids of the navigation phase (after the alignment), at least one: GNSS position,
    the speed log, the DVL, or a plug-in's (a module of ``plugins`` registers it,
    ``runs.aid_registry.register``; its section is then ``aiding.<name>``).  The
    error-state Kalman filter of the alignment (``estimation.filters.ErrorStateKF``)
    carries on and updates every ``interval_s`` with what the aids have then."""
    gnss: Optional[GnssSection] = Field(None, description="GNSS position fixes")
    speed_log: Optional[SpeedLogSection] = Field(None, description="EM speed log (speed through water)")
    dvl: Optional[DvlSection] = Field(None, description="Doppler velocity log (velocity over ground, body axes)")
    interval_s: float = bounded_field(0.0, 600.0, "the filter's predict/update interval [s] (a whole "
                               "number of IMU samples; the aids' epochs fall on it)", True, 1.0)
    plugins: list[_PLUGIN] = Field([], max_length=20, description="aid plug-ins to import first: "
                                   "module names or .py files (``insbench.plugins``)")
    _plugged: dict = PrivateAttr(default_factory=dict)

    @model_validator(mode="wrap")
    @classmethod
    def _with_plugins(cls, data, handler):
        """Import the plug-ins, validate each plug-in aid's section with its own class (its
        errors located under its key), the rest as usual; at least one aid."""
        if not isinstance(data, dict):
            return handler(data)
        plugins = data.get("plugins", [])
        if isinstance(plugins, list):
            from insbench import plugins as user_modules
            for where in plugins:
                if isinstance(where, str) and len(where) <= 300 and re.fullmatch(PLUGIN_PATTERN, where):
                    try:
                        user_modules.imported(where)
                    except user_modules.PluginError as e:
                        raise ValueError(f"plugins: {e}") from None
        plugged, errors = {}, []
        for name, value in data.items():
            if name in AID_SECTIONS:
                try:
                    plugged[name] = AID_SECTIONS[name].model_validate(value)
                except ValidationError as e:
                    errors += [dict(type=d["type"], loc=(name,) + tuple(d["loc"]), input=d["input"],
                                    ctx=d.get("ctx", {})) for d in e.errors()]
        if errors:
            raise ValidationError.from_exception_data(cls.__name__, errors)
        aiding = handler({k: v for k, v in data.items() if k not in plugged})
        aiding._plugged.update(plugged)
        if not aiding.present():
            raise ValueError("give at least one aid: gnss, speed_log or dvl"
                             + "".join(f", {n}" for n in AID_SECTIONS))
        return aiding

    @model_serializer(mode="wrap")
    def _with_plugged(self, handler):
        d = handler(self)
        d.update({k: v.model_dump() for k, v in self._plugged.items()})
        return d

    def present(self):
        """{name: section} of the aids given: the built-ins in the order of ``AIDS``, then
        the plug-ins' in the order they registered."""
        built_in = {k: getattr(self, k) for k in AIDS if getattr(self, k) is not None}
        return built_in | {k: self._plugged[k] for k in AID_SECTIONS if k in self._plugged}


#: the built-in aids a scenario can name, in the order their models are asked
AIDS = ("gnss", "speed_log", "dvl")
