"""ptpopt: energy-saving point-to-point motions at unchanged cycle time.

The common case is one call::

    import ptpopt
    robot = ptpopt.load_robot("planar_2r")
    result = ptpopt.optimize(robot, q_start, q_goal)
    result.energy_ref, result.energy_opt, result.optimal.at_time(0.1)

Units are SI throughout: [rad], [rad/s], [s], [N m], [J].

The package root exports the names of that workflow (``__all__``, 21 names).
Everything else is imported from its stage: the motion laws from
:mod:`ptpopt.laws`, the exceptions from :mod:`ptpopt.exceptions`, the
bound from :mod:`ptpopt.bound`, the law options from :mod:`ptpopt.optimize`,
and each tuning constant from the module that defines it.
"""

from .energy import EnergyBreakdown, EnergyModel, energy
from .exceptions import InvalidInputError, PtpoptError
from .laws import Trajectory
from .model.drives import Drive
from .model.kinematics import planar_ik
from .model.library import bundled_robots
from .model.loader import load_robot
from .model.robot import Robot
from .optimize import available_laws, optimize
from .optimize.result import Result, Status
from .outputs.replay import replay_html
from .problem import PTPProblem, build_problem
from .program import ProgramResult, optimize_program
from .version import __version__

__all__ = [
    "Drive",
    "EnergyBreakdown",
    "EnergyModel",
    "InvalidInputError",
    "PTPProblem",
    "ProgramResult",
    "PtpoptError",
    "Result",
    "Robot",
    "Status",
    "Trajectory",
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
]
