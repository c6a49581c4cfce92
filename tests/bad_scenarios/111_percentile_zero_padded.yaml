# a zero-padded percentile (YAML 1.1 reads 0050 as octal 40), named by its field
name: bad
site: {lat_deg: 36.0}
errors: {preset: paper_section4}
analysis: {percentiles: [5, 0050]}
