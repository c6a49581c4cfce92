name: bad
site: {lat_dg: 36.0}
errors: {preset: paper_section4}
