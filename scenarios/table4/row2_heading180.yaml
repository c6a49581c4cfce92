# insbench scenario: Table 4 row 2
# Paper (Kim et al., Table 4, 24 h TRMS): 1.04 nmi with the section-4 errors, 1.1 nmi with all errors.
extends: base/table4.yaml
name: table4_row2_heading180
description: >-
  Table 4 row 2: stationary; align at 0 deg, navigate at 180 deg. Reading: the ship (or turntable) turns 180 deg clockwise at 13 deg/s, the row-3 rate, as soon as navigation starts (the sense does not matter here: counter-clockwise gives the same TRMS within 0.1 %).
  Latitude 36 deg N (the only latitude the paper names). Every run aligns for 1 h at
  heading 0 deg, then navigates free-inertial for 24 h; TRMS is counted from the end of
  the alignment.
motion:
  speed_kn: 0
  heading_deg: 0
  heading_segments:
    - {type: turn_by, angle_deg: 180, rate_dps: 13}
