name: bad
site: {lat_deg: 88.0}
errors: {preset: paper_section4}
motion: {speed_kn: 30, heading_deg: 0}
