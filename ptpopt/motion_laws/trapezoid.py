"""Compatibility alias of :mod:`ptpopt.laws.trapezoid` (the same module object)."""

import sys

from ..laws import trapezoid as _target

sys.modules[__name__] = _target
