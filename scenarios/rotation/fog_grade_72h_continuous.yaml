# insbench scenario: rotation modulation (issue 17). The covariance analyses use the table
# (insbench covariance, budget, spec, scan) and the Monte-Carlo (insbench run: the truth turns the IMU).
extends: ../examples/fog_grade_72h.yaml
name: rotation_fog_grade_72h_continuous
description: >-
  The 72 h FOG example (scenarios/examples/fog_grade_72h.yaml: 0.00046 deg/h, 0.00046 deg/sqrt(h), 10 ug) with continuous one-way rotation about the vertical at 6 deg/s; covariance step 10 s (six per table turn).
  The table is stopped at its zero position for the coarse alignment and turns from the
  start of the fine alignment on. The fine filter estimates the accelerometer biases too
  (filter_states b_g, b_a): a turning table makes them observable, and the tilt it leaves
  then does not hold the last position's bias.
turntable: {scheme: continuous, rate_dps: 6}
analysis: {covariance_step_s: 10}
alignment: {filter_states: [b_g, b_a]}
