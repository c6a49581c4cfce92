"""Truth: the ship's exact trajectory (``trajectory``), named manoeuvres (``motions``) and the
ideal IMU increments it gives (``ideal_imu``)."""
