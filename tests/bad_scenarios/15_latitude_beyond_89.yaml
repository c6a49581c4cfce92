name: bad
site: {lat_deg: 89.5}
errors: {preset: paper_section4}
