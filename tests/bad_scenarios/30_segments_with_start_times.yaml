name: bad
site: {lat_deg: 36.0}
errors: {preset: paper_section4}
motion:
  heading_segments:
    - {type: hold, duration_h: 2, start_h: 0}
    - {type: hold, duration_h: 2, start_h: 1}
