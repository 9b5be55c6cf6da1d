"""Compatibility alias of :mod:`ptpopt.laws.lobe` (the same module object)."""

import sys

from ..laws import lobe as _target

sys.modules[__name__] = _target
