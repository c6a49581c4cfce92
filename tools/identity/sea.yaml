extends: ../../scenarios/examples/sea_state_10kn.yaml
name: id_sea
imu: {rate_hz: 50, output_interval_s: 60}
navigation: {duration_h: 2}
analysis: {runs: 3, seed: 5, covariance_step_s: 1}
outputs: {recording: false}
