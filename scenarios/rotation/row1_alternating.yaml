# insbench scenario: rotation modulation (issue 17). The covariance analyses use the table
# (insbench covariance, budget, spec, scan) and the Monte-Carlo (insbench run: the truth turns the IMU).
extends: ../table4/row1_stationary.yaml
name: rotation_row1_alternating
description: >-
  Table 4 row 1 with the IMU turning about the vertical at 6 deg/s through 360 deg and back (the vertical gyro's scale factor undone each period).
  The table is stopped at its zero position for the coarse alignment and turns from the
  start of the fine alignment on. The fine filter estimates the accelerometer biases too
  (filter_states b_g, b_a): a turning table makes them observable, and the tilt it leaves
  then does not hold the last position's bias.
turntable: {scheme: alternating, rate_dps: 6, angle_deg: 360}
alignment: {filter_states: [b_g, b_a]}
