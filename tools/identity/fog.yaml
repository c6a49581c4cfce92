extends: ../../scenarios/examples/fog_grade_72h.yaml
name: id_fog
imu: {rate_hz: 20, output_interval_s: 60}
navigation: {duration_h: 4}
analysis: {runs: 3, seed: 9}
outputs: {recording: false}
