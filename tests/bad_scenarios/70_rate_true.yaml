name: bad
site: {lat_deg: 36.0}
errors: {preset: paper_section4}
imu: {rate_hz: true}
