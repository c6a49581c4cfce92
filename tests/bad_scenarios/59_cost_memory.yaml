name: bad
site: {lat_deg: 36.0}
errors: {preset: paper_section4}
imu: {rate_hz: 100, output_interval_s: 0.01}
outputs: {decimation_s: 0.01}
navigation: {duration_h: 720}
analysis: {runs: 100}
