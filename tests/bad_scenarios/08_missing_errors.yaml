name: bad
site: {lat_deg: 36.0}
