name: bad
site: {lat_deg: 36.0}
errors: {preset: paper_section4, set: all, additional: {gyro_sf_ppm: 1.0e6}}
