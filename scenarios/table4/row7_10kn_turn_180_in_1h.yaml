# insbench scenario: Table 4 row 7
# Paper (Kim et al., Table 4, 24 h TRMS): 1.09 nmi with the section-4 errors, 1.14 nmi with all errors.
extends: base/table4_underway.yaml
name: table4_row7_10kn_turn_180_in_1h
description: >-
  Table 4 row 7: 10 knots, turn 180 deg during the first hour, then hold course. Reading: a constant-rate clockwise turn of 180 deg/h starting when navigation starts (counter-clockwise: 1.122 instead of 1.117 nmi).
  Latitude 36 deg N (the only latitude the paper names). Every run aligns for 1 h at
  heading 0 deg, then navigates free-inertial for 24 h; TRMS is counted from the end of
  the alignment.
motion:
  speed_kn: 10
  heading_deg: 0
  heading_segments:
    - {type: turn_by, angle_deg: 180, rate_dps: 0.05}
