"""Motion laws: reference trapezoid, zero-displacement laws, trajectories."""

from .double_trapezoid import DoubleTrapezoid
from .motion_law import MotionLaw, SumLaw, Trajectory
from .piecewise_linear import PiecewiseLinearLaw
from .trapezoid import Trapezoid

__all__ = [
    "DoubleTrapezoid",
    "MotionLaw",
    "PiecewiseLinearLaw",
    "SumLaw",
    "Trajectory",
    "Trapezoid",
]
