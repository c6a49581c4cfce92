# insbench scenario: Table 4 row 3
# Paper (Kim et al., Table 4, 24 h TRMS): 0.83 nmi with the section-4 errors, 0.87 nmi with all errors.
extends: base/table4.yaml
name: table4_row3_turn90_every_2h
description: >-
  Table 4 row 3: stationary; after aligning at 0 deg, turn 90 deg every 2 h. Reading: the extracted text's "13%/sec" is a turn rate of 13 deg/s; each cycle holds 2 h then turns 90 deg clockwise; twelve cycles cover the 24 h (counter-clockwise gives the same TRMS within 0.5 %).
  Latitude 36 deg N (the only latitude the paper names). Every run aligns for 1 h at
  heading 0 deg, then navigates free-inertial for 24 h; TRMS is counted from the end of
  the alignment.
motion:
  speed_kn: 0
  heading_deg: 0
  heading_segments:
    - type: repeat
      count: 12
      segments:
        - {type: hold, duration_h: 2}
        - {type: turn_by, angle_deg: 90, rate_dps: 13}
