name: bad
site: {lat_deg: 36.0}
errors: {preset: paper_section4}
analysis: {covariance_step_s: 1.0e-6}
