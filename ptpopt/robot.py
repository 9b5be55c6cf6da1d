"""Compatibility alias: the robot model lives in :mod:`ptpopt.model.robot`.

The old module path keeps working; it is the same module object, so private
names and monkeypatching behave as before.
"""

import sys

from .model import robot as _target

sys.modules[__name__] = _target
