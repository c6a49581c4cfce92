"""The paper's own data (Kim et al., the ship's RLG INS): what insbench compares against.

Table 4 (24 h TRMS [nmi] per row, with the section-4 errors and with all errors) and the
specification of its Figs 2-4.  The readings of the paper's wording for each row are in
the scenario files (``scenarios/table4/``); the closed forms in ``analysis.index``.
"""

#: the paper's Table 4 (nmi, 24 h TRMS): row -> (section-4 errors, all errors)
TABLE4_NMI = {1: (0.95, 0.98), 2: (1.04, 1.10), 3: (0.83, 0.87), 4: (0.89, 0.92),
              5: (0.92, 0.94), 6: (0.97, 1.01), 7: (1.09, 1.14)}

#: the sensor errors of the paper's Figs 2-4, in the scenario's field units
FIG_SPEC = dict(gyro_bias_dph=0.001, arw_dpsh=0.001, accel_bias_ug=50.0)

#: the latitude [deg] and TRMS horizon [h] the paper's figures and Table 4 use
LAT_DEG, HOURS = 36.0, 24.0
