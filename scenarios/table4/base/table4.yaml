# insbench base scenario for the rows of the paper's Table 4 (Kim et al.): what every row
# shares. Each row file says `extends: base/table4.yaml` and adds its name, description and
# motion; the rows that align underway extend base/table4_underway.yaml instead. Not a
# scenario by itself (no name, no motion).
site:
  lat_deg: 36.0
  lon_deg: 127.0
  height_m: 0.0
errors:
  set: section4            # the table4 command runs every row with section4 and with all
  preset: paper_section4   # 30 ug, 0.0011 deg/h, 0.0011 deg/sqrt(h) (section 4 of the paper)
  additional:              # added for the "all errors" column; the paper gives no values.
    # Chosen as typical of the hardware class, not fitted to the paper's numbers:
    # a 32 cm ring-laser gyro has a scale-factor error of a few ppm and, after
    # calibration, axis misalignments of a few arc seconds (Titterton & Weston 2004,
    # ch. 6, RLG performance; large-path-length RLG data sheets quote SF stability of
    # 1-5 ppm); a navigation-grade quartz pendulous accelerometer keeps its scale factor
    # to some tens of ppm and its residual misalignment to about 10 arcsec (QA-3000-class
    # data sheets: SF stability < 60 ppm).
    gyro_sf_ppm: 2.0
    gyro_misalignment_arcsec: 3.0
    accel_sf_ppm: 50.0
    accel_misalignment_arcsec: 10.0
alignment:
  method: analytic          # levelling + gyrocompassing over the coarse window, at rest
  duration_h: 1.0           # coarse 300 s, then the fine filter with zero-velocity updates
  coarse_s: 300
  interval_s: 1.0
  velocity_sigma_mps: 0.01  # zero-velocity measurement noise (ship at the quay)
navigation:
  duration_h: 24
imu:
  rate_hz: 100
  output_interval_s: 60
analysis:
  covariance_step_s: 10
  runs: 100
  seed: 2026
outputs:
  decimation_s: 60
