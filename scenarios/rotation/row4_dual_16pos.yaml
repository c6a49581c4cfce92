# insbench scenario: rotation modulation (issue 17). The covariance analyses use the table
# (insbench covariance, budget, spec, scan) and the Monte-Carlo (insbench run: the truth turns the IMU).
extends: ../table4/row4_10kn_turn_360_per_24h.yaml
name: rotation_row4_dual_16pos
description: >-
  Table 4 row 4 with the 16-position dual-axis sequence (300 s each, slews at 10 deg/s one axis at a time, ramped at 10 deg/s^2).
  The table is stopped at its zero position for the coarse alignment and turns from the
  start of the fine alignment on. The fine filter estimates the accelerometer biases too
  (filter_states b_g, b_a): a turning table makes them observable, and the tilt it leaves
  then does not hold the last position's bias.
turntable: {scheme: indexed, positions: dual_16pos, dwell_s: 300, slew_rate_dps: 10}
alignment: {filter_states: [b_g, b_a]}
