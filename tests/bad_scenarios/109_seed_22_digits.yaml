# a seed the YAML reader refuses for its size: named by its field, not by its line only
name: bad
site: {lat_deg: 36.0}
errors: {preset: paper_section4}
analysis: {seed: 7777777777777777777777}
