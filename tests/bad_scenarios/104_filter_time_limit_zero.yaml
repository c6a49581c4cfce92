# a time limit of 0 s for a driven filter's call: every call would time out
extends: ../../scenarios/aided/check_gnss_outage.yaml
name: bad
filter: {type: ekf, time_limit_s: 0}
