"""insbench: a test bench for navigation-grade (ship's) strapdown inertial navigation.

Frames and conventions are stated once, in ``insbench.earth``; units in
``insbench.units``.
"""

__version__ = "0.1.0"
