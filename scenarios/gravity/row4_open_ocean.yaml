# insbench scenario: Table 4 row 4 (10 kn, turning 360 deg a day, aligned underway) in an
# open-ocean gravity field; the INS uses normal gravity.
# The field: deflections of 10 arcsec (1 sigma, each component), the low end of the 10-30
# arcsec rms that the inertial recovery of deflections met in mid-ocean areas ("Direct
# Recovery of Deflections of the Vertical Using an Inertial Navigator", IEEE Trans.
# Geoscience Electronics 10(2), 1972); an anomaly of 25 mGal (no share while the vertical
# channel is held); each component third-order Gauss-Markov along the track (Jordan,
# J. Geophys. Res. 77(20), 1972). The half-value correlation distance, 40 km, is this
# bench's assumption (the long wavelengths of an abyssal plain), not a published fit.
extends: ../table4/row4_10kn_turn_360_per_24h.yaml
name: gravity_row4_open_ocean
description: >-
  Table 4 row 4 navigating 24 h in an open-ocean gravity field (10 arcsec, 25 mGal, 40 km)
  that the INS does not compensate.
gravity:
  model: gauss_markov3
  dov_sigma_arcsec: 10
  anomaly_sigma_mgal: 25
  correlation_km: 40
