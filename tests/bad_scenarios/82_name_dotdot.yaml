name: ..
site: {lat_deg: 36.0}
errors: {preset: paper_section4}
