extends: 95_extends_itself.yaml
name: bad
site: {lat_deg: 36.0}
errors: {preset: paper_section4}
