"""ptpopt: energy-saving point-to-point motions at unchanged cycle time.

The common case is one call::

    import ptpopt
    robot = ptpopt.load_robot("planar_2r")
    result = ptpopt.optimize(robot, q_start, q_goal)
    result.energy_ref, result.energy_opt, result.optimal.at_time(0.1)

Units are SI throughout: [rad], [rad/s], [s], [N m], [J].
"""

from .drives import Drive
from .energy import EnergyBreakdown, EnergyModel, JointEnergy, energy
from .exceptions import (
    DriveError,
    InfeasibleMotion,
    InvalidInputError,
    JointLimitViolation,
    PtpoptError,
    UnknownJointError,
    URDFError,
)
from .kinematics import planar_ik
from .motion_laws import (
    DoubleTrapezoid,
    MotionLaw,
    PiecewiseLinearLaw,
    SumLaw,
    Trajectory,
    Trapezoid,
)
from .optimize import available_laws, optimize
from .problem import PTPProblem, build_problem
from .result import JointParameters, Result
from .robot import Robot, bundled_robots, load_robot
from .visualization import replay_html, replay_html_cases

__version__ = "0.1.0"

__all__ = [
    "DoubleTrapezoid",
    "Drive",
    "DriveError",
    "EnergyBreakdown",
    "EnergyModel",
    "InfeasibleMotion",
    "InvalidInputError",
    "JointEnergy",
    "JointLimitViolation",
    "JointParameters",
    "MotionLaw",
    "PTPProblem",
    "PiecewiseLinearLaw",
    "PtpoptError",
    "Result",
    "Robot",
    "SumLaw",
    "Trajectory",
    "Trapezoid",
    "URDFError",
    "UnknownJointError",
    "__version__",
    "available_laws",
    "build_problem",
    "bundled_robots",
    "energy",
    "load_robot",
    "optimize",
    "planar_ik",
    "replay_html",
    "replay_html_cases",
]
