# insbench scenario: GNSS-aided navigation at sea with a 1 h outage (not in the paper)
name: aided_gnss_24h_outage_1h_at_6h
description: >-
  10 knots on course 040 deg, the paper's section-4 IMU (30 ug, 0.0011 deg/h, 0.0011
  deg/sqrt(h)), aligned underway for 1 h (inertial-frame coarse alignment, 0.05 m/s reference
  velocity), then 24 h of navigation aided by GNSS position at 1 Hz (1.5 m north and east,
  3 m down, white; the antenna 20 m forward and 25 m up of the IMU), with no GNSS from 6 h to
  7 h after the alignment. The error-state Kalman filter of the alignment carries on and
  estimates the gyro and accelerometer biases; the Monte-Carlo RMS of the north and east
  errors is reported beside the filter's own sigma (summary.json, errors_at_end).
site: {lat_deg: 36.0, lon_deg: 127.0}
motion: {speed_kn: 10, heading_deg: 40}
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
  gnss:
    rate_hz: 1
    position_sigma_m: [1.5, 1.5, 3.0]
    lever_arm_m: [20.0, 0.0, -25.0]
    outages: {windows_h: [[6, 7]]}
imu: {rate_hz: 100, output_interval_s: 60}
analysis: {runs: 8, seed: 14, covariance_step_s: 10}
