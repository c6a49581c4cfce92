extends: ../../scenarios/aided/gnss_24h_outage_1h_at_6h.yaml
name: bad
aiding: {gnss: {outages: {windows_h: [[7, 6]]}}}
