name: bad
site: {lat_deg: 36.0}
errors: {preset: paper_section4}
alignment: {duration_h: 1.0e6}
