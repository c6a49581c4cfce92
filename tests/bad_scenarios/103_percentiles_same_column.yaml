# two percentiles that print as the same column (p5): it crashed after the Monte-Carlo
extends: ../../scenarios/aided/check_gnss_outage.yaml
name: bad
analysis: {percentiles: [5.0, 5.0000001, 95.0]}
