"""Compatibility alias: the random-chain generator lives in :mod:`ptpopt.model.chains`.

The old module path keeps working; it is the same module object, so private
names and monkeypatching behave as before.
"""

import sys

from .model import chains as _target

sys.modules[__name__] = _target
