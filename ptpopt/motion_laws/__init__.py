"""Compatibility alias: the motion laws live in :mod:`ptpopt.laws`."""

from ..laws import (
    DoubleTrapezoid,
    MotionLaw,
    PiecewiseLinearLaw,
    SumLaw,
    Trajectory,
    Trapezoid,
)

__all__ = [
    "DoubleTrapezoid",
    "MotionLaw",
    "PiecewiseLinearLaw",
    "SumLaw",
    "Trajectory",
    "Trapezoid",
]
