name: bad
site: {lat_deg: 36}
errors: {preset: paper_section4, section4: {gyro_bias_dph: 0.001}}
