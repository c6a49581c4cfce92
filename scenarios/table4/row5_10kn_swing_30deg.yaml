# insbench scenario: Table 4 row 5
# Paper (Kim et al., Table 4, 24 h TRMS): 0.92 nmi with the section-4 errors, 0.94 nmi with all errors.
extends: base/table4_underway.yaml
name: table4_row5_10kn_swing_30deg
description: >-
  Table 4 row 5: 10 knots, heading swings back and forth at +-30 deg per 2 h. Reading: "+-30 deg/2 h" is a rate of 30 deg per 2 h with alternating sign, i.e. a triangle wave of amplitude 30 deg about the base course 0 with period 8 h (0 -> +30 in 2 h, -> -30 in 4 h, -> 0 in 2 h). A sine of the same amplitude and period gives 0.926 instead of 0.929 nmi.
  Latitude 36 deg N (the only latitude the paper names). Every run aligns for 1 h at
  heading 0 deg, then navigates free-inertial for 24 h; TRMS is counted from the end of
  the alignment.
motion:
  speed_kn: 10
  heading_deg: 0
  heading_segments:
    - {type: swing, amplitude_deg: 30, period_h: 8, duration_h: 24, wave: triangle}
