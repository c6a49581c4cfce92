name: bad
site: {lat_deg: 36.0}
errors:
  section4: {gyro_bias_dph: 1.0e300}
