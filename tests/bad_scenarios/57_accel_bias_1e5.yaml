name: bad
site: {lat_deg: 36.0}
errors:
  section4: {accel_bias_ug: 1.0e5}
