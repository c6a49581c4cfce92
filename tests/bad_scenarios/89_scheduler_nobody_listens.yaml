name: bad
site: {lat_deg: 36.0}
errors: {preset: paper_section4}
analysis: {runs: 1, scheduler: "tcp://127.0.0.1:9"}
