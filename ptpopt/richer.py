"""Compatibility alias: the piecewise-linear solver is :mod:`ptpopt.optimize.piecewise_linear`.

The old module path keeps working; it is the same module object, so private
names and monkeypatching behave as before.
"""

import sys

from .optimize import piecewise_linear as _target

sys.modules[__name__] = _target
