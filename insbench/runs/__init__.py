"""Runs: one align-then-navigate batch (``run``), the Monte-Carlo (``seeding``, ``worker``,
``executors``, ``montecarlo``, ``summary``), the results folder (``storage``), the cost guard
(``cost``), a scenario's study (``study``), Table 4 (``table4``) and perfect-sensor drift
(``drift``)."""
