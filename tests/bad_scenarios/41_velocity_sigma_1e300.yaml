name: bad
site: {lat_deg: 36.0}
errors: {preset: paper_section4}
alignment: {velocity_sigma_mps: 1.0e300}
