# insbench scenario: Table 4 row 4
# Paper (Kim et al., Table 4, 24 h TRMS): 0.89 nmi with the section-4 errors, 0.92 nmi with all errors.
extends: base/table4_underway.yaml
name: table4_row4_10kn_turn_360_per_24h
description: >-
  Table 4 row 4: 10 knots, after alignment turn continuously at 360 deg/24 h. Reading: the paper gives no sense of rotation; here counter-clockwise (to port, heading decreasing, -15 deg/h). The sense matters: with the section-4 errors the covariance TRMS is 0.914 nmi counter-clockwise and 1.143 nmi clockwise (a rotation with the Earth's sense near the 24 h period couples with the Earth-rate error oscillation). Alignment while steaming at 10 kn on course 0, with a reference velocity.
  Latitude 36 deg N (the only latitude the paper names). Every run aligns for 1 h at
  heading 0 deg, then navigates free-inertial for 24 h; TRMS is counted from the end of
  the alignment.
motion:
  speed_kn: 10
  heading_deg: 0
  heading_segments:
    - {type: turn, rate_dps: -0.004166666666666667, duration_h: 24}   # -15 deg/h: 360 deg in 24 h
