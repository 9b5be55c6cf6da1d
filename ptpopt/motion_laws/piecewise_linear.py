"""Compatibility alias of :mod:`ptpopt.laws.piecewise_linear` (the same module object)."""

import sys

from ..laws import piecewise_linear as _target

sys.modules[__name__] = _target
