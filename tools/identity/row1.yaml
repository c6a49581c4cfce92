extends: ../../scenarios/table4/row1_stationary.yaml
name: id_row1
errors: {set: all}
imu: {rate_hz: 20, output_interval_s: 60}
navigation: {duration_h: 6}
analysis: {runs: 5, seed: 3}
outputs: {recording: false}
