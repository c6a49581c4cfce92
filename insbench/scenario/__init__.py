"""Scenarios: the YAML a user writes (``files``), its validated, immutable model (``schema``).

The schema's classes carry field units in their key names and convert to the library's SI
objects with one method each (``Scenario.trajectory``, ``Scenario.imu_spec``,
``Scenario.alignment_config``, ``Scenario.timing``).
"""

from insbench.scenario.files import load, loads
from insbench.scenario.schema import json_schema, Scenario, ScenarioError

__all__ = ["Scenario", "ScenarioError", "json_schema", "load", "loads"]
