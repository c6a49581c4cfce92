"""The studies built on the engine: a scenario's study, filters compared on the same runs, the
consistency check, error budgets and the spec solver, parameter scans, Table 4, perfect-sensor
drift and the pyins cross-check.  A study calls the engine (``runs``) through its public
names and hands what it computed to ``outputs``; the engine never imports a study.
"""
