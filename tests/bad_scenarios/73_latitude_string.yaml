name: bad
site: {lat_deg: "36"}
errors: {preset: paper_section4}
