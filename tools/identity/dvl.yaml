extends: ../../scenarios/aided/dvl_24h_lock_loss.yaml
name: id_dvl
alignment: {duration_h: 0.25, coarse_s: 300}
navigation: {duration_h: 2}
# the shipped lock loss at 12 h is after this run's end (refused since issue 37): left out
aiding: {dvl: {outages: {windows_h: []}}}
imu: {rate_hz: 20, output_interval_s: 60}
analysis: {runs: 3, seed: 9, covariance_step_s: 10}
outputs: {recording: false}
