# insbench scenario: high latitude (not in the paper)
name: high_latitude_75N
description: >-
  Stationary at 75 deg N with the section-4 errors. Gyrocompassing degrades as 1/cos L
  (the east gyro bias term of the heading error grows 2.9 times from 36 deg N) and the
  Foucault period shortens to 24.8 h.
site: {lat_deg: 75.0, lon_deg: 15.0}
errors: {preset: paper_section4}
alignment: {duration_h: 1}
navigation: {duration_h: 24}
analysis: {runs: 50, seed: 75}
