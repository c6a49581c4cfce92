# insbench scenario: Table 4 row 1
# Paper (Kim et al., Table 4, 24 h TRMS): 0.95 nmi with the section-4 errors, 0.98 nmi with all errors.
extends: base/table4.yaml
name: table4_row1_stationary
description: >-
  Table 4 row 1: stationary; align at heading 0 deg and navigate at 0 deg.
  Latitude 36 deg N (the only latitude the paper names). Every run aligns for 1 h at
  heading 0 deg, then navigates free-inertial for 24 h; TRMS is counted from the end of
  the alignment.
motion:
  speed_kn: 0
  heading_deg: 0
  heading_segments: []
