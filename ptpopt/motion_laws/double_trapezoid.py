"""Compatibility alias of :mod:`ptpopt.laws.double_trapezoid` (the same module object)."""

import sys

from ..laws import double_trapezoid as _target

sys.modules[__name__] = _target
