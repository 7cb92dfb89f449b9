"""Independent oracles for the tests: roboticstoolbox-python models of a derive Robot.

The construction lives in :mod:`derive.check.oracles` (``derive verify`` uses it too); this module
re-exports it so the tests have one import site.
"""

from __future__ import annotations

from derive.check.oracles import ToolboxOracle, full_configuration, moving_columns, toolbox_robot

__all__ = ["ToolboxOracle", "full_configuration", "moving_columns", "toolbox_robot"]
