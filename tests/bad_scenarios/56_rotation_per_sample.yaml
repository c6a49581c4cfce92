name: bad
site: {lat_deg: 36.0}
errors: {preset: paper_section4}
imu: {rate_hz: 10, output_interval_s: 60}
motion:
  heading_segments: [{type: turn_by, angle_deg: 90, rate_dps: 60}]
