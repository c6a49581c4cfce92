"""Sensors: the IMU error model (``imu_errors``: specification, per-run realisation,
corruption of the true increments)."""
