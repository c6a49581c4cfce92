name: bad
site: {lat_deg: 36.0}
errors: {preset: paper_section4}
outputs: {dir: /dev/null/out}
analysis: {runs: 1}
