# insbench scenario: rotation modulation (issue 17). The covariance analyses use the table
# (insbench covariance, budget, spec, scan) and the Monte-Carlo (insbench run: the truth turns the IMU).
extends: ../table4/row1_stationary.yaml
name: rotation_row1_continuous
description: >-
  Table 4 row 1 (stationary, 36 deg N, section-4 errors) with the IMU turning continuously one way about the vertical at 6 deg/s (a turn a minute).
  The table is stopped at its zero position for the coarse alignment and turns from the
  start of the fine alignment on. The fine filter estimates the accelerometer biases too
  (filter_states b_g, b_a): a turning table makes them observable, and the tilt it leaves
  then does not hold the last position's bias.
turntable: {scheme: continuous, rate_dps: 6}
alignment: {filter_states: [b_g, b_a]}
