name: bad
site: {lat_deg: 36.0}
errors: {preset: paper_section4}
motion:
  heading_segments: [{type: turn_by, angle_deg: 90, rate_dps: 1.0e6}]
