# an outage window that starts after the run ends: it validated and simulated nothing (the
# user believed an outage was run)
extends: ../../scenarios/aided/check_gnss_outage.yaml
name: bad
aiding: {gnss: {outages: {windows_h: [[0.1, 0.2], [0.6, 0.7]]}}}
