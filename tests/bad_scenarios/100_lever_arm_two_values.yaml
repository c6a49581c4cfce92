extends: ../../scenarios/aided/gnss_24h_outage_1h_at_6h.yaml
name: bad
aiding: {gnss: {lever_arm_m: [1.0, 2.0]}}
