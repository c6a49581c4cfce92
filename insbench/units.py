"""Unit conversions at the user boundary: field units -> SI, in one place.

Inside insbench every quantity is SI (m, s, rad, m/s, m/s^2, rad/s).  Users
write sensor specifications and motions in the units of the field; the factors
below are the only place where those are converted.  Multiply a field value
by the factor to get SI; divide an SI value by it to get the field unit.

Noise densities follow IEEE Std 952/1528: a random-walk coefficient N means
the integrated noise has standard deviation N*sqrt(t), i.e. the rate noise is
white with two-sided power spectral density N**2.  With that convention
1 ug/sqrt(Hz) = 1 ug*sqrt(s) and 1 deg/sqrt(h) = (pi/180)/60 rad/sqrt(s).
"""

import math

G0 = 9.80665  #: standard gravity used for "g" units [m/s^2] (BIPM)

DEG = math.pi / 180.0  #: degree -> rad
ARCSEC = DEG / 3600.0  #: arc second -> rad
HOUR = 3600.0  #: hour -> s
DPH = DEG / HOUR  #: deg/h -> rad/s
DPS = DEG  #: deg/s -> rad/s
DPSH = DEG / math.sqrt(HOUR)  #: deg/sqrt(h) -> rad/sqrt(s)   (angle random walk)
UG = 1e-6 * G0  #: micro-g -> m/s^2
UG_PER_RTHZ = UG  #: ug/sqrt(Hz) -> (m/s^2)/sqrt(Hz) = m/s/sqrt(s) (velocity random walk)
PPM = 1e-6  #: part per million -> dimensionless
KNOT = 1852.0 / 3600.0  #: knot -> m/s
NMI = 1852.0  #: nautical mile -> m
URAD = 1e-6  #: micro-radian -> rad
MGAL = 1e-5  #: milligal -> m/s^2 (gravity anomaly)
KM = 1000.0  #: kilometre -> m
