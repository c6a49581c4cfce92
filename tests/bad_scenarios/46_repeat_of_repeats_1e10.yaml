name: bad
site: {lat_deg: 36.0}
errors: {preset: paper_section4}
motion:
  heading_segments:
    - type: repeat
      count: 100000
      segments:
        - type: repeat
          count: 100000
          segments: [{type: hold, duration_h: 1}]
