"""The scenario's ``gravity:`` section: the true gravity field along the track and what the
INS knows of it (``truth.gravity``; signs and models there).

    gravity: {model: constant, dov_arcsec: [xi, eta], anomaly_mgal: A}
    gravity: {model: gauss_markov3, dov_sigma_arcsec: S, anomaly_sigma_mgal: A, correlation_km: D}
    gravity: {model: grid, file: PATH}

xi is the north-south deflection, positive when the plumb line points south of the
ellipsoid's normal; eta the east-west one, positive when it points west; the anomaly is
positive where gravity is stronger.  Each may add ``compensation: {residual_fraction: f}``
(the INS models 1 - f of the true field) or ``compensation: {file: PATH}`` (the INS's own
grid, subtracted).  Grid files (``truth.gravity.read_grid``) are relative to the working
directory, like a filter's file; their sha256 is part of the scenario's identity.
"""

import hashlib
from typing import Annotated, Literal, Optional, Union

from pydantic import Field, model_validator

from insbench import units as u
from insbench.scenario.fields import Model, bounded_field

#: [arcsec] the largest deflection a field may have: the Earth's largest are about 1 arcmin
#: (over trenches and seamounts); 120 leaves room for a stress case
MAX_DOV_ARCSEC = 120.0
#: [mGal] the largest anomaly: the Earth's reach about 400 mGal
MAX_ANOMALY_MGAL = 500.0
#: [km] the correlation distance of the Gauss-Markov field: a few km over rough sea floor
#: to hundreds of km in the open ocean's long wavelengths
MIN_CORRELATION_KM, MAX_CORRELATION_KM = 1.0, 2000.0
#: the longest path a grid file's name may have
MAX_PATH = 4096


def _grid(path, where):
    """The grid at ``path`` (``truth.gravity.read_grid``), or a ValueError naming ``where``."""
    from insbench.truth.gravity import read_grid
    return read_grid(path, where)


class Compensation(Model):
    """What the INS knows of the field: exactly one of the residual fraction and a grid."""
    residual_fraction: Optional[float] = bounded_field(
        0.0, 1.0, "the fraction of the true field the INS's model leaves [-]", default=None)
    file: Optional[Annotated[str, Field(min_length=1, max_length=MAX_PATH)]] = Field(
        None, description="the INS's grid of the field (the grid file format), subtracted from the truth")

    @model_validator(mode="after")
    def _one(self):
        if (self.residual_fraction is None) == (self.file is None):
            raise ValueError("give exactly one of residual_fraction and file")
        if self.file is not None:
            _grid(self.file, "gravity.compensation.file")
        return self


class _Field(Model):
    compensation: Optional[Compensation] = Field(None, description="what the INS knows of the field "
                                                 "(none: it uses normal gravity)")

    def _known(self, field):
        """``field`` (a truth.gravity.GravityField) with the compensation applied."""
        from dataclasses import replace
        c = self.compensation
        if c is None:
            return field
        if c.file is not None:
            return replace(field, compensation=_grid(c.file, "gravity.compensation.file"))
        return replace(field, fraction=c.residual_fraction)

    def files(self):
        """{field: path} of the grid files the section reads."""
        out = {}
        if getattr(self, "file", None):
            out["file"] = self.file
        if self.compensation is not None and self.compensation.file:
            out["compensation.file"] = self.compensation.file
        return out

    def file_digests(self):
        """{field: sha256} of the grid files (part of the scenario's identity)."""
        out = {}
        for key, path in self.files().items():
            try:
                out[key] = hashlib.sha256(open(path, "rb").read()).hexdigest()
            except OSError:
                out[key] = "unreadable"
        return out


class ConstantField(_Field):
    """One deflection and anomaly everywhere."""
    model: Literal["constant"] = Field(description="the field's model: constant, one deflection and anomaly everywhere")
    dov_arcsec: Annotated[list[Annotated[float, bounded_field(-MAX_DOV_ARCSEC, MAX_DOV_ARCSEC, "deflection [arcsec]")]],
                          Field(min_length=2, max_length=2)] = Field(
        description="[xi, eta]: north-south (+ plumb line south of the normal) and east-west (+ west) [arcsec]")
    anomaly_mgal: float = bounded_field(-MAX_ANOMALY_MGAL, MAX_ANOMALY_MGAL, "gravity anomaly [mGal]",
                                        default=0.0)

    def field(self, lat):
        from insbench.earth import gravity
        from insbench.truth import gravity as g
        d = g.deflection_disturbance(self.dov_arcsec[0] * u.ARCSEC, self.dov_arcsec[1] * u.ARCSEC,
                                     self.anomaly_mgal * u.MGAL, gravity(lat, 0.0))
        return self._known(g.GravityField(constant=d))


class GaussMarkovField(_Field):
    """A random field along the track: each component third-order Gauss-Markov in distance."""
    model: Literal["gauss_markov3"] = Field(description="the field's model: gauss_markov3, a random field, third-order Gauss-Markov along the track")
    dov_sigma_arcsec: float = bounded_field(0.0, MAX_DOV_ARCSEC, "each deflection's sigma [arcsec]")
    anomaly_sigma_mgal: float = bounded_field(0.0, MAX_ANOMALY_MGAL, "the anomaly's sigma [mGal]",
                                              default=0.0)
    correlation_km: float = bounded_field(MIN_CORRELATION_KM, MAX_CORRELATION_KM,
                                          "the half-value correlation distance [km]")

    def field(self, lat):
        from insbench.earth import gravity
        from insbench.truth import gravity as g
        gamma = gravity(lat, 0.0)
        sigma = [gamma * self.dov_sigma_arcsec * u.ARCSEC] * 2 + [self.anomaly_sigma_mgal * u.MGAL]
        return self._known(g.GravityField(random=g.GaussMarkov3(sigma, self.correlation_km * u.KM)))


class GridField(_Field):
    """The field from a grid file (``truth.gravity.read_grid``'s format)."""
    model: Literal["grid"] = Field(description="the field's model: grid, the field from a grid file")
    file: Annotated[str, Field(min_length=1, max_length=MAX_PATH)] = Field(
        description="the grid file: lat_deg,lon_deg,xi_arcsec,eta_arcsec,anomaly_mgal")

    @model_validator(mode="after")
    def _readable(self):
        _grid(self.file, "gravity.file")
        return self

    def field(self, lat):
        from insbench.truth import gravity as g
        return self._known(g.GravityField(grid=_grid(self.file, "gravity.file")))


GravitySection = Annotated[Union[ConstantField, GaussMarkovField, GridField], Field(discriminator="model")]
