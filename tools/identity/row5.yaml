extends: ../../scenarios/table4/row5_10kn_swing_30deg.yaml
name: id_row5
errors: {set: all}
imu: {rate_hz: 20, output_interval_s: 60}
alignment: {feedback_biases: true, position_sigma_m: 5.0, filter_states: [b_g, b_a]}
navigation: {duration_h: 6}
analysis: {runs: 5, seed: 7}
outputs: {recording: false}
