name: bad
site: {lat_deg: -90}
errors: {preset: paper_section4}
