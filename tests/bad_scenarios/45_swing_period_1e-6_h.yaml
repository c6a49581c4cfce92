name: bad
site: {lat_deg: 36.0}
errors: {preset: paper_section4}
motion:
  heading_segments: [{type: swing, amplitude_deg: 30, period_h: 1.0e-6, duration_h: 24}]
