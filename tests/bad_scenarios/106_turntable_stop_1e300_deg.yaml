# a stop at 1e300 deg: it validated and ran
extends: ../../scenarios/rotation/row1_indexed_4pos.yaml
name: bad
turntable: {positions: null, positions_deg: [0, 1.0e300]}
