# insbench scenario: a short consistency study for `insbench check` (not in the paper)
name: check_gnss_outage
description: >-
  A study sized for a consistency check in CI: the section-4 IMU at rest (its errors all
  modelled by the filter: gyro and accelerometer biases, the angle random walk), a 10 min
  alignment at the quay, then 30 min aided by GNSS position at 0.2 Hz (3 m per axis) with
  no GNSS from 10 to 20 min, at 10 Hz. `insbench check` judges the filter at the end of
  the alignment, before the outage, at its end, 10 min after it and at the end, each test
  on its own runs.
site: {lat_deg: 36.0, lon_deg: 127.0}
errors: {preset: paper_section4}
alignment:
  method: analytic
  duration_h: 0.16666666666666666
  coarse_s: 300
  interval_s: 1.0
  filter_states: [b_g, b_a]
navigation: {duration_h: 0.5}
aiding:
  interval_s: 5.0
  gnss:
    rate_hz: 0.2
    position_sigma_m: [3.0, 3.0, 3.0]
    outages: {windows_h: [[0.16666666666666666, 0.3333333333333333]]}
imu: {rate_hz: 10, output_interval_s: 60}
analysis: {runs: 64, seed: 23, covariance_step_s: 10}
outputs: {decimation_s: 60}
