name: bad
site: {lat_deg: 36.0}
errors: {preset: paper_section4}
motion:
  sea_state:
    pitch_deg: [{amplitude: 100, period_s: 60}]
