# insbench scenario: Table 4 row 5
# Paper (Kim et al., Table 4, 24 h TRMS): 0.92 nmi with the section-4 errors, 0.94 nmi with all errors.
name: table4_row5_10kn_swing_30deg
description: >-
  Table 4 row 5: 10 knots, heading swings back and forth at +-30 deg per 2 h. Reading: "+-30 deg/2 h" is a rate of 30 deg per 2 h with alternating sign, i.e. a triangle wave of amplitude 30 deg about the base course 0 with period 8 h (0 -> +30 in 2 h, -> -30 in 4 h, -> 0 in 2 h). A sine of the same amplitude and period gives 0.926 instead of 0.929 nmi.
  Latitude 36 deg N (the only latitude the paper names). Every run aligns for 1 h at
  heading 0 deg, then navigates free-inertial for 24 h; TRMS is counted from the end of
  the alignment.
site:
  lat_deg: 36.0
  lon_deg: 127.0
  height_m: 0.0
motion:
  speed_kn: 10
  heading_deg: 0
  heading_segments:
    - {type: swing, amplitude_deg: 30, period_h: 8, duration_h: 24, wave: triangle}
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
  method: inertial          # inertial-frame coarse alignment on the moving ship
  duration_h: 1.0           # coarse 600 s, then the fine filter with reference velocity
  coarse_s: 600
  interval_s: 1.0
  velocity_sigma_mps: 0.05  # external reference velocity (GNSS or log), 1 Hz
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
