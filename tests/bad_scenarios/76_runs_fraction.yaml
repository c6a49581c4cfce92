name: bad
site: {lat_deg: 36.0}
errors: {preset: paper_section4}
analysis: {runs: 10.5}
