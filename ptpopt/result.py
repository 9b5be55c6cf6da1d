"""Compatibility alias: the optimiser's result lives in :mod:`ptpopt.optimize.result`.

The old module path keeps working; it is the same module object, so private
names and monkeypatching behave as before.
"""

import sys

from .optimize import result as _target

sys.modules[__name__] = _target
