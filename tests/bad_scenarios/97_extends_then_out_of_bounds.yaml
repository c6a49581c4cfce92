extends: ../../scenarios/table4/base/table4.yaml
name: bad
errors: {section4: {gyro_bias_dph: 5}}
