"""Compatibility alias: planar inverse kinematics lives in :mod:`ptpopt.model.kinematics`.

The old module path keeps working; it is the same module object, so private
names and monkeypatching behave as before.
"""

import sys

from .model import kinematics as _target

sys.modules[__name__] = _target
