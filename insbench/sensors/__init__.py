"""Sensors: the IMU error model (``imu_errors``: specification, per-run realisation,
corruption of the true increments) and the aiding sensors simulated from the truth
(``aids``: GNSS, speed log, DVL, outages)."""
