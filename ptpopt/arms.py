"""Compatibility alias: the library of bundled arms lives in :mod:`ptpopt.model.library`.

The old module path keeps working; it is the same module object, so private
names and monkeypatching behave as before.
"""

import sys

from .model import library as _target

sys.modules[__name__] = _target
