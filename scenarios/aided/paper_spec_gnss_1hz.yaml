# insbench scenario: the paper's spec INS aided by GNSS at 1 Hz (not in the paper)
name: aided_paper_spec_gnss_1hz
description: >-
  The INS the paper specifies for 1 nmi TRMS in 24 h at 36 deg N (section 4: 30 ug,
  0.0011 deg/h, 0.0011 deg/sqrt(h)), at rest at the quay: the 1 h analytic alignment of
  Table 4, then 24 h aided by GNSS position at 1 Hz (1.5 m north and east, 3 m down, white;
  the antenna 20 m forward and 25 m up). Free inertial it reaches about 1 nmi TRMS; aided,
  the position error is the filtered GNSS noise, a fraction of a metre, and the filter
  estimates the gyro and accelerometer biases.
site: {lat_deg: 36.0, lon_deg: 127.0}
errors: {preset: paper_section4}
alignment:
  method: analytic
  duration_h: 1
  coarse_s: 300
  filter_states: [b_g, b_a]
navigation: {duration_h: 24}
aiding:
  interval_s: 1.0
  gnss:
    rate_hz: 1
    position_sigma_m: [1.5, 1.5, 3.0]
    lever_arm_m: [20.0, 0.0, -25.0]
imu: {rate_hz: 100, output_interval_s: 60}
analysis: {runs: 8, seed: 15, covariance_step_s: 10}
