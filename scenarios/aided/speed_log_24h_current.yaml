# insbench scenario: speed-log-aided navigation in a sea current (not in the paper)
name: aided_speed_log_24h_current
description: >-
  10 knots due north, the paper's section-4 IMU, aligned underway for 1 h, then 24 h aided
  by an EM log (speed through water along the fore axis, 1 Hz, 0.05 m/s noise, 0.5 % scale
  factor) in a 0.5 kn northerly set with a Gauss-Markov part (0.2 kn, 2 h). The log cannot
  tell the current from the ship's motion, and the filter does not model it: the position
  error grows with the current's along-track part times the elapsed time, which the
  filter's own sigma does not show (compare errors_at_end in summary.json).
site: {lat_deg: 36.0, lon_deg: 127.0}
motion: {speed_kn: 10, heading_deg: 0}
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
  speed_log:
    rate_hz: 1
    sigma_mps: 0.05
    scale_factor_sigma_ppm: 5000
    current_kn: [0.5, 0.0]
    current_gm_sigma_kn: 0.2
    current_gm_tau_s: 7200
    lever_arm_m: [30.0, 0.0, 5.0]
imu: {rate_hz: 100, output_interval_s: 60}
analysis: {runs: 8, seed: 15, covariance_step_s: 10}
