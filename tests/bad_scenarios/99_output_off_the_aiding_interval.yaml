extends: ../../scenarios/aided/gnss_24h_outage_1h_at_6h.yaml
name: bad
aiding: {interval_s: 0.7, gnss: {rate_hz: 1}}
