extends: 42
name: bad
site: {lat_deg: 36.0}
errors: {preset: paper_section4}
