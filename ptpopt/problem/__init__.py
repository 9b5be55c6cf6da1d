"""The PTP problem: the move, its reference motion and the checks every candidate passes.

:mod:`.reference`: :func:`build_problem` validates a move and builds the
:class:`PTPProblem` (cycle time, reference trapezoids, bottleneck, the exact
feasible box of the added laws); :func:`as_problem` takes either a robot
and a move or that problem (what :func:`ptpopt.optimize` and the bound
accept). :mod:`.constraints`: the drive limits and the one
:class:`CandidateValidator` every law's candidate goes through.
"""

from .constraints import CandidateValidator, Validated
from .reference import (
    ALPHA_RANGE,
    DEFAULT_ACCEL_FRACTION,
    DURATION_RTOL,
    MIN_ACCEL_FRACTION,
    MIN_ACCEL_TIME,
    MIN_MOVE,
    POSITION_ITER,
    POSITION_MARGIN,
    POSITION_RTOL,
    SPEED_MARGIN,
    PTPProblem,
    as_problem,
    build_problem,
    min_duration,
    peak_acceleration,
    peak_acceleration_step,
    velocity_zeros,
)

__all__ = [
    "ALPHA_RANGE",
    "DEFAULT_ACCEL_FRACTION",
    "DURATION_RTOL",
    "MIN_ACCEL_FRACTION",
    "MIN_ACCEL_TIME",
    "MIN_MOVE",
    "POSITION_ITER",
    "POSITION_MARGIN",
    "POSITION_RTOL",
    "SPEED_MARGIN",
    "CandidateValidator",
    "PTPProblem",
    "Validated",
    "as_problem",
    "build_problem",
    "min_duration",
    "peak_acceleration",
    "peak_acceleration_step",
    "velocity_zeros",
]
