# insbench scenario: the FOG-grade 72 h example (examples/fog_grade_72h.yaml: 0.00046 deg/h,
# 0.00046 deg/sqrt(h), 10 ug) steaming at 10 kn, aligned underway, in the open-ocean field of
# row4_open_ocean.yaml (its sources and assumptions there); the INS uses normal gravity.
extends: ../examples/fog_grade_72h.yaml
name: gravity_fog_72h_10kn_open_ocean
description: >-
  A FOG-grade INS (sized by the closed form for 1 nmi TRMS in 72 h at rest) steaming 72 h at
  10 kn on course 0 in an open-ocean gravity field (10 arcsec, 25 mGal, 40 km).
motion: {speed_kn: 10, heading_deg: 0}
alignment: {method: inertial, coarse_s: 600, interval_s: 1.0, velocity_sigma_mps: 0.05}
gravity:
  model: gauss_markov3
  dov_sigma_arcsec: 10
  anomaly_sigma_mgal: 25
  correlation_km: 40
