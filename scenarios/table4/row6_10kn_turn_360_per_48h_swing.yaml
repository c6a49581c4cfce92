# insbench scenario: Table 4 row 6
# Paper (Kim et al., Table 4, 24 h TRMS): 0.97 nmi with the section-4 errors, 1.01 nmi with all errors.
extends: base/table4_underway.yaml
name: table4_row6_10kn_turn_360_per_48h_swing
description: >-
  Table 4 row 6: 10 knots, turn at 360 deg/48 h with the +-30 deg/2 h swing on top. Reading: the row-5 triangle swing about a base course that turns counter-clockwise at 7.5 deg/h, the sense chosen for row 4 (clockwise gives 0.906 instead of 0.991 nmi with the section-4 errors).
  Latitude 36 deg N (the only latitude the paper names). Every run aligns for 1 h at
  heading 0 deg, then navigates free-inertial for 24 h; TRMS is counted from the end of
  the alignment.
motion:
  speed_kn: 10
  heading_deg: 0
  heading_segments:
    - {type: swing, amplitude_deg: 30, period_h: 8, duration_h: 24, wave: triangle, drift_dps: -0.0020833333333333333}   # drift -7.5 deg/h: 180 deg in 24 h
