extends: ../../scenarios/aided/check_gnss_outage.yaml
name: id_ekf
# the driven path (issue 28): the total-state EKF through the filter interface, alignment and aided navigation
filter: {type: ekf}
analysis: {runs: 2, seed: 7, covariance_step_s: 10}
outputs: {recording: false}
