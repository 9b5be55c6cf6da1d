"""Compatibility alias of :mod:`ptpopt.laws.motion_law` (the same module object)."""

import sys

from ..laws import motion_law as _target

sys.modules[__name__] = _target
