# a perfect GNSS fix: R = 0, which the filter divides by (it crashed the run with a LinAlgError)
extends: ../../scenarios/aided/check_gnss_outage.yaml
name: bad
aiding: {gnss: {position_sigma_m: [0.0, 0.0, 0.0]}}
