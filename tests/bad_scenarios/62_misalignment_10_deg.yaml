name: bad
site: {lat_deg: 36.0}
errors:
  section4: {accel_misalignment_arcsec: 36000}
