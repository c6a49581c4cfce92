name: bad
site: {lat_deg: 36.0}
errors: {preset: paper_section4}
motion:
  sea_state:
    heave_m: [{amplitude: 1.0e7, period_s: 10}]
