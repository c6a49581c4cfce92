# an alternating swing of 1e-9 deg: it validated and then ran for hours (legs of microseconds)
extends: ../../scenarios/rotation/row1_alternating.yaml
name: bad
turntable: {angle_deg: 1.0e-9}
