"""ptpopt: energy-saving point-to-point motions at unchanged cycle time.

The common case is one call::

    import ptpopt
    robot = ptpopt.load_robot("planar_2r")
    result = ptpopt.optimize(robot, q_start, q_goal)
    result.energy_ref, result.energy_opt, result.optimal.at_time(0.1)

Units are SI throughout: [rad], [rad/s], [s], [N m], [J].
"""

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
from .laws import (
    DoubleTrapezoid,
    MotionLaw,
    PiecewiseLinearLaw,
    SumLaw,
    Trajectory,
    Trapezoid,
)
from .model.drives import Drive
from .model.kinematics import planar_ik
from .model.library import bundled_robots
from .model.loader import load_robot
from .model.robot import Robot
from .optimize import available_laws, optimize
from .optimize.result import JointParameters, Result, Status
from .outputs.replay import replay_html, replay_html_cases
from .problem import PTPProblem, build_problem
from .program import ProgramError, ProgramResult, optimize_program
from .version import __version__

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
    "ProgramError",
    "ProgramResult",
    "PtpoptError",
    "Result",
    "Robot",
    "Status",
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
    "optimize_program",
    "planar_ik",
    "replay_html",
    "replay_html_cases",
]
