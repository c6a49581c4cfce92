# insbench scenario: Table 4 row 4 in a rough-area gravity field (seamounts, trenches,
# ridges); the INS uses normal gravity.
# The field: deflections of 30 arcsec (1 sigma each), the high end of the mid-ocean rms the
# inertial recovery met (IEEE Trans. Geoscience Electronics 10(2), 1972); an anomaly of 60
# mGal; a half-value correlation distance of 10 km: this bench's assumption (the short
# wavelengths over rough topography), not a published fit.
extends: ../table4/row4_10kn_turn_360_per_24h.yaml
name: gravity_row4_rough_area
description: >-
  Table 4 row 4 navigating 24 h in a rough-area gravity field (30 arcsec, 60 mGal, 10 km) that
  the INS does not compensate.
gravity:
  model: gauss_markov3
  dov_sigma_arcsec: 30
  anomaly_sigma_mgal: 60
  correlation_km: 10
