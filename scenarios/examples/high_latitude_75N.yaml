# insbench scenario: high latitude (not in the paper)
name: high_latitude_75N
description: >-
  Stationary at 75 deg N with the section-4 errors. Gyrocompassing degrades as 1/cos L
  (the east gyro bias term of the heading error grows 3.1 times from 36 deg N) and the
  Foucault period shortens to 24.8 h; yet the 24 h TRMS is lower than at 36 deg N
  (covariance 0.70 nmi), because the growing longitude term scales with cos L.
site: {lat_deg: 75.0, lon_deg: 15.0}
errors: {preset: paper_section4}
alignment: {duration_h: 1}
navigation: {duration_h: 24}
analysis: {runs: 50, seed: 75}
