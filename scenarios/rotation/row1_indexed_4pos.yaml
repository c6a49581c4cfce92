# insbench scenario: rotation modulation (issue 17). The covariance analyses use the table
# (insbench covariance, budget, spec, scan) and the Monte-Carlo (insbench run: the truth turns the IMU).
extends: ../table4/row1_stationary.yaml
name: rotation_row1_indexed_4pos
description: >-
  Table 4 row 1 with 4-position single-axis indexing about the vertical: stops at 0, 180, 90 and 270 deg, 300 s each, slews at 10 deg/s.
  The table is stopped at its zero position for the coarse alignment and turns from the
  start of the fine alignment on. The fine filter estimates the accelerometer biases too
  (filter_states b_g, b_a): a turning table makes them observable, and the tilt it leaves
  then does not hold the last position's bias.
turntable: {scheme: indexed, positions: 4pos, dwell_s: 300, slew_rate_dps: 10}
alignment: {filter_states: [b_g, b_a]}
