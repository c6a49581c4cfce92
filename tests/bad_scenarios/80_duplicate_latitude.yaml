name: bad
site:
  lat_deg: 36.0
  lat_deg: 45.0
errors: {preset: paper_section4}
