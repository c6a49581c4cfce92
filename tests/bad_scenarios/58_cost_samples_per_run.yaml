name: bad
site: {lat_deg: 36.0}
errors: {preset: paper_section4}
imu: {rate_hz: 10000}
navigation: {duration_h: 720}
