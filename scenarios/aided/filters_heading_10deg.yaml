# insbench scenario: the ES-KFs, EKF and UKF on the same runs after a 10 deg heading error at sea
name: aided_filters_heading_10deg
description: >-
  A filter comparison (run it with `insbench compare`, which runs each filter on the same
  runs). 10 knots in sea state (roll 5 deg / 10 s, pitch 2 deg / 7 s), zig-zagging +-30 deg
  about course 040 (sine, 10 min period), the paper's section-4 IMU. The coarse alignment
  is inertial-frame underway; every run's heading is then put 10 deg off
  (alignment.heading_offset_deg, of which the filter is told: its initial heading sigma is
  10 deg). Fine alignment for 30 min against a 0.05 m/s reference velocity, then 1 h aided
  by GNSS position at 1 Hz. The filters estimate the gyro and accelerometer biases and
  feed them back. With a 10 deg heading error the error model's small-angle form is off
  by 1.5 per cent (1 - sin(psi)/psi); whether that matters is what the study shows
  (`insbench compare ... --filters eskf,eskf_truth,ekf,examples/filters/ukf.py:NavigationUKF`:
  the truth-linearised ES-KF knows the true attitude, the others linearise at their own).
site: {lat_deg: 36.0, lon_deg: 127.0}
motion:
  speed_kn: 10
  heading_deg: 40
  heading_segments:
    - {type: swing, amplitude_deg: 30, period_h: 0.16666666666666666, duration_h: 2, wave: sine}
  sea_state:
    roll_deg: [{amplitude: 5, period_s: 10}]
    pitch_deg: [{amplitude: 2, period_s: 7, phase_deg: 17}]
errors: {preset: paper_section4}
alignment:
  method: inertial
  duration_h: 0.5
  coarse_s: 300
  velocity_sigma_mps: 0.05
  filter_states: [b_g, b_a]
  feedback_biases: true
  heading_offset_deg: 10
navigation: {duration_h: 1}
aiding:
  interval_s: 1.0
  gnss:
    rate_hz: 1
    position_sigma_m: [1.5, 1.5, 3.0]
filter: {type: eskf}
imu: {rate_hz: 50, output_interval_s: 10}
analysis: {runs: 16, seed: 21, covariance_step_s: 10}
outputs: {decimation_s: 10}
