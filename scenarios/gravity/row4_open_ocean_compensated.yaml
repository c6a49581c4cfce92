# insbench scenario: row4_open_ocean.yaml with the field compensated: the INS's model leaves
# 20 % of it (residual_fraction 0.2; an assumption, of the order of a 5 mGal residual of a
# gravity grid over a field of 25 mGal rms: Kwon & Jekeli 2005 compensate with a 2 arcmin grid
# at 5 mGal).
extends: row4_open_ocean.yaml
name: gravity_row4_open_ocean_compensated
description: >-
  Table 4 row 4 in the open ocean field, the INS compensating 80 % of it.
gravity:
  compensation: {residual_fraction: 0.2}
