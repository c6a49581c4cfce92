name: bad
errors: {preset: paper_section4}
