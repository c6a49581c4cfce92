name: bad
site: {lat_deg: 36.0}
errors:
  section4: {gyro_gm_dph: 0.001, gyro_gm_tau_s: 1.0e-300}
