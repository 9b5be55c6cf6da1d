"""Motion laws: reference trapezoid, zero-displacement laws, trajectories."""

from .double_trapezoid import DoubleTrapezoid
from .motion_law import MotionLaw, SumLaw, Trajectory
from .trapezoid import Trapezoid

__all__ = ["DoubleTrapezoid", "MotionLaw", "SumLaw", "Trajectory", "Trapezoid"]
