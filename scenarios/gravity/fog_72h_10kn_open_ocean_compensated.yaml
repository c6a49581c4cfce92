# insbench scenario: fog_72h_10kn_open_ocean.yaml with the field compensated to 20 %
# (residual_fraction 0.2: the assumption of row4_open_ocean_compensated.yaml).
extends: fog_72h_10kn_open_ocean.yaml
name: gravity_fog_72h_10kn_open_ocean_compensated
description: >-
  The FOG-grade INS steaming 72 h in the open-ocean field, compensating 80 % of it.
gravity:
  compensation: {residual_fraction: 0.2}
