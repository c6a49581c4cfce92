name: [unclosed
site: {lat_deg: 36}
