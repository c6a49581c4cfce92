"""Truth: the ship's exact trajectory (``trajectory``), named manoeuvres (``motions``), the
ideal IMU increments it gives (``ideal_imu``) and the IMU's turntable (``turntable``)."""
