"""ptpopt: energy-saving point-to-point motions at unchanged cycle time."""

from .drives import Drive
from .exceptions import (
    DriveError,
    InfeasibleMotion,
    InvalidInputError,
    JointLimitViolation,
    PtpoptError,
    UnknownJointError,
    URDFError,
)
from .robot import Robot, bundled_robots, load_robot

__version__ = "0.1.0"

__all__ = [
    "Drive",
    "DriveError",
    "InfeasibleMotion",
    "InvalidInputError",
    "JointLimitViolation",
    "PtpoptError",
    "Robot",
    "URDFError",
    "UnknownJointError",
    "__version__",
    "bundled_robots",
    "load_robot",
]
