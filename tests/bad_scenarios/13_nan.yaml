name: bad
site: {lat_deg: .nan}
errors: {preset: paper_section4}
