name: bad
site: {lat_deg: 36}
errors: {section4: {gyro_bias_dph: -0.001}}
