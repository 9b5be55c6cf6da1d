"""Compatibility alias: the browser replay lives in :mod:`ptpopt.outputs.replay`.

The old module path keeps working; it is the same module object, so private
names and monkeypatching behave as before.
"""

import sys

from .outputs import replay as _target

sys.modules[__name__] = _target
