name: bad
site: {lat_deg: 36.0}
errors: {preset: paper_section4}
alignment: {position_sigma_m: 1.0e-300}
