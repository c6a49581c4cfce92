# a periodic schedule whose first gap starts after the run ends
extends: ../../scenarios/aided/check_gnss_outage.yaml
name: bad
aiding: {gnss: {outages: {windows_h: [], period_h: 0.2, length_h: 0.05, start_h: 0.5}}}
