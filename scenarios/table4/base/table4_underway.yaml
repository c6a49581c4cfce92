# insbench base scenario: the Table 4 rows that steam at 10 kn align underway, with an
# inertial-frame coarse alignment and a reference velocity, instead of at the quay.
extends: table4.yaml
alignment:
  method: inertial          # inertial-frame coarse alignment on the moving ship
  duration_h: 1.0           # coarse 600 s, then the fine filter with reference velocity
  coarse_s: 600
  interval_s: 1.0
  velocity_sigma_mps: 0.05  # external reference velocity (GNSS or log), 1 Hz
