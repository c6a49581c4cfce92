# insbench scenario: DVL-bottom-track-aided navigation with losses of bottom lock (not in the paper)
name: aided_dvl_24h_lock_loss
description: >-
  5 knots on course 120 deg over shallow water, the paper's section-4 IMU, aligned underway
  for 1 h, then 24 h aided by a DVL (body-frame velocity over ground, 1 Hz, 0.01 m/s per
  axis, 0.2 % scale factor, 0.1 deg mounting misalignment, 10 m aft and 3 m below the IMU),
  which loses bottom lock for 10 min every 2 h (from 1 h) and for the whole of 12 h to 13 h.
  Scale factor and misalignment are not in the filter: they leave a position error that
  grows with the distance run (about 1 to 2 per mille, Tang et al. 2013), beside the
  filter's own sigma in summary.json.
site: {lat_deg: 36.0, lon_deg: 127.0}
motion: {speed_kn: 5, heading_deg: 120}
errors: {preset: paper_section4}
alignment:
  method: inertial
  duration_h: 1
  coarse_s: 600
  velocity_sigma_mps: 0.05
  filter_states: [b_g, b_a]
navigation: {duration_h: 24}
aiding:
  interval_s: 1.0
  dvl:
    rate_hz: 1
    sigma_mps: 0.01
    scale_factor_sigma_ppm: 2000
    misalignment_sigma_deg: 0.1
    lever_arm_m: [-10.0, 0.0, 3.0]
    outages: {windows_h: [[12, 13]], period_h: 2, length_h: 0.16666666666666666, start_h: 1}
imu: {rate_hz: 100, output_interval_s: 60}
analysis: {runs: 8, seed: 16, covariance_step_s: 10}
