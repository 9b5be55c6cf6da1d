"""Direct transcription: a move's optimal-control problem on one mesh, solved by IPOPT.

The cycle is cut into mesh intervals; each joint's acceleration is constant
on each interval, so ``q`` is a C1 piecewise-quadratic spline
(:mod:`.spline`). The torques at the Gauss-Legendre points are NLP variables
tied to Pinocchio's RNEA by CasADi callbacks (:mod:`.dynamics`), the
clearance is a distance constraint at mesh nodes (:mod:`.clearance`), and
:mod:`.mesh` builds the NLP that :func:`solve_mesh` (:mod:`.nlp`) hands to
IPOPT (``pip install ptpopt[bound]``: CasADi, loaded by :func:`load_casadi`).

Two stages use it: the bound (:func:`ptpopt.bound.energy_bound`) and the
piecewise-linear law's start and fast search
(:mod:`ptpopt.optimize.piecewise_linear`).
"""

from .clearance import Clearance
from .nlp import leaves_position_limits, load_casadi, solve_mesh, split_state
from .spline import Solution, spline_at

__all__ = [
    "Clearance",
    "Solution",
    "leaves_position_limits",
    "load_casadi",
    "solve_mesh",
    "spline_at",
    "split_state",
]
