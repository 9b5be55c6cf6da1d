"""Compatibility alias: the drive data lives in :mod:`ptpopt.model.drives`.

The old module path keeps working; it is the same module object, so private
names and monkeypatching behave as before.
"""

import sys

from .model import drives as _target

sys.modules[__name__] = _target
