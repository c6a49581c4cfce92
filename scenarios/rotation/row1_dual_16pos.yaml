# insbench scenario: rotation modulation (issue 17). The covariance analyses use the table
# (insbench covariance, budget, spec, scan) and the Monte-Carlo (insbench run: the truth turns the IMU).
extends: ../table4/row1_stationary.yaml
name: rotation_row1_dual_16pos
description: >-
  Table 4 row 1 with a 16-position dual-axis indexing sequence: the outer (vertical) axis at 0, 180, 90, 270 deg for each inner (forward) axis angle 0, 180, 90, 270 deg, 300 s each, slews at 10 deg/s one axis at a time (outer first), every start and stop ramped at 10 deg/s^2.
  The table is stopped at its zero position for the coarse alignment and turns from the
  start of the fine alignment on. The fine filter estimates the accelerometer biases too
  (filter_states b_g, b_a): a turning table makes them observable, and the tilt it leaves
  then does not hold the last position's bias.
turntable: {scheme: indexed, positions: dual_16pos, dwell_s: 300, slew_rate_dps: 10}
alignment: {filter_states: [b_g, b_a]}
