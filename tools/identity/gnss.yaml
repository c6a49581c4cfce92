extends: ../../scenarios/aided/check_gnss_outage.yaml
name: id_gnss
analysis: {runs: 4, seed: 7, covariance_step_s: 10}
outputs: {recording: false}
