# insbench scenario: a FOG-grade system in the class of the paper's Table 1 (M7: 1 nmi / 72 h)
name: fog_grade_72h
description: >-
  Stationary at 36 deg N, 72 h of navigation. Gyro bias and random walk from
  `insbench spec --hours 72 --accel-bias-ug 10` (0.00046 deg/h and 0.00046 deg/sqrt(h),
  eq 48 + eq 58 for 1 nmi TRMS in 72 h), accelerometer bias 10 ug.
site: {lat_deg: 36.0, lon_deg: 127.0}
errors:
  section4: {gyro_bias_dph: 0.00046, arw_dpsh: 0.00046, accel_bias_ug: 10}
alignment: {duration_h: 2}
navigation: {duration_h: 72}
imu: {rate_hz: 50, output_interval_s: 60}
analysis: {covariance_step_s: 30, runs: 50, seed: 72}
outputs: {decimation_s: 300}
