name: bad
site: {lat_deg: 36.0}
errors: {preset: paper_section4}
navigation: {duration_h: 2024-01-01}
