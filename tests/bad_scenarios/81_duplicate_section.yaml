name: bad
site: {lat_deg: 36.0}
errors: {preset: paper_section4}
site: {lat_deg: 50.0}
