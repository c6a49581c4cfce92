# insbench scenario: a moving ship in a seaway (not in the paper)
name: sea_state_10kn
description: >-
  10 knots on course 040 deg with roll 5 deg / 10 s, pitch 2 deg / 7 s and heave 1 m / 8 s,
  section-4 errors plus velocity random walk. The vertical channel is held at the reference
  height, so heave does not enter the horizontal errors.
site: {lat_deg: 36.0, lon_deg: 127.0}
motion:
  speed_kn: 10
  heading_deg: 40
  sea_state:
    roll_deg: [{amplitude: 5, period_s: 10}]
    pitch_deg: [{amplitude: 2, period_s: 7, phase_deg: 17}]
    heave_m: [{amplitude: 1, period_s: 8}]
errors:
  preset: paper_section4
  set: all
  additional: {vrw_ug_rthz: 10}
alignment: {method: inertial, duration_h: 1, coarse_s: 600, velocity_sigma_mps: 0.05}
navigation: {duration_h: 24}
imu: {rate_hz: 100, output_interval_s: 60}
analysis: {covariance_step_s: 1, runs: 50, seed: 7}
