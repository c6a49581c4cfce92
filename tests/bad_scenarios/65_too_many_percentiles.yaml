name: bad
site: {lat_deg: 36.0}
errors: {preset: paper_section4}
analysis: {percentiles: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 23, 24]}
