name: bad
site: {lat_deg: 36.0}
errors: {preset: paper_section4}
imu: {rate_hz: 100}
motion:
  sea_state:
    roll_deg: [{amplitude: 0.001, period_s: 0.005}]
