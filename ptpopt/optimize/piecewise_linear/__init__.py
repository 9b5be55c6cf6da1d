"""``law="piecewise-linear"``: the piecewise-linear added law's solver (see :mod:`.solver`)."""

from .knots import knot_times
from .solver import (
    DEFAULT_KNOTS,
    FAST_MAX_TIME,
    FELL_BACK,
    MAX_KNOTS,
    SEARCHES,
    KnotObjective,
    PiecewiseLinearOptions,
    single_threaded_blas,
    solve,
)

__all__ = [
    "DEFAULT_KNOTS",
    "FAST_MAX_TIME",
    "FELL_BACK",
    "MAX_KNOTS",
    "SEARCHES",
    "KnotObjective",
    "PiecewiseLinearOptions",
    "knot_times",
    "single_threaded_blas",
    "solve",
]
