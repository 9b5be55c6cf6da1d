"""Compatibility alias: the matplotlib figures lives in :mod:`ptpopt.outputs.plots`.

The old module path keeps working; it is the same module object, so private
names and monkeypatching behave as before.
"""

import sys

from .outputs import plots as _target

sys.modules[__name__] = _target
