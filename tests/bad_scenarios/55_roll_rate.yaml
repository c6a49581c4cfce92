name: bad
site: {lat_deg: 36.0}
errors: {preset: paper_section4}
motion:
  sea_state:
    roll_deg: [{amplitude: 40, period_s: 3}]
