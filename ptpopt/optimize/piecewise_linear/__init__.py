r"""The solver of ``law="piecewise-linear"``: piecewise-linear added velocity.

Onto every free joint ``k`` (optionally also onto the bottleneck) a
:class:`~ptpopt.laws.piecewise_linear.PiecewiseLinearLaw` is added:
a velocity that is linear between knots ``tau_j`` and zero at ``0`` and
``T``, with knot velocities ``w_k`` and zero displacement ``c^T w_k = 0``.
The knots are ``knots`` uniform interior points, the reference's breakpoints
``Ta`` and ``T - Ta``, and the breakpoints of the double-trapezoid optimum
(so that the paper's optimum is one point of the family):

.. math::

    \min_{w} E(w) \quad \text{s.t.} \quad c^\top w_k = 0,\;
    |v_{ref,k}(\tau_j) + w_{k,j}| \le \dot q_{lim,k},\;
    q_{min,k} \le q_{ref,k}(t) + d_k(t; w_k) \le q_{max,k}.

The executed velocity is piecewise linear with its breakpoints among the
knots, so the speed limits at the knots are the exact limits (linear
inequalities on ``w``); the position limits are linear in ``w`` at any time
and are imposed on a time grid, then checked exactly on the result.

Search. The equality is removed by writing ``w_k = N z_k`` with ``N`` an
orthonormal basis of ``c``'s complement. SLSQP (linear inequality
constraints) optimises all joints' ``z`` together with exact gradients
(:meth:`KnotObjective.gradient`). It starts from the direct transcription's
optimum on the uniform knots (:mod:`.start`:
IPOPT with the exact Hessian, started at the double-trapezoid optimum) where
that applies, else from the double-trapezoid optimum (and, with
``from_reference``, also from the reference). SLSQP alone stays in the
double trapezoid's basin: on the Panda's move 0 of ``dev/quality/quality.py`` it
ends at 12.47 J where the transcription's start ends at 8.37 J (bound (a)
7.98 J). The result is never worse than the double-trapezoid optimum, whose
breakpoints are knots.

Fast search (``search="fast"``, :mod:`.fast`): the
direct transcription on the uniform knots from the reference alone, checked
exactly; no double-trapezoid solve and no SLSQP, so not guaranteed below the
double-trapezoid optimum. Where it cannot give a result, this search runs.

Reshaping the bottleneck (``reshape_bottleneck=True``). The bottleneck is at
its speed limit only while cruising; the same law added to it can make it
faster in its accelerating and braking phases and (never faster than the
limit) slower while cruising, keeping ``T`` and the goal. This is the setting
of :func:`ptpopt.bound.energy_bound` variant ``"b"``.

Layout: :mod:`.options` (:class:`PiecewiseLinearOptions`), :mod:`.knots`
(the knots, the motion of a set of knot velocities), :mod:`.objective`
(:class:`KnotObjective`), :mod:`.constraints` (the linear constraints),
:mod:`.clearance` (the clearance as a constraint), :mod:`.start` (the
direct transcription's start), :mod:`.fast` (the fast search),
:mod:`.slsqp` (the SLSQP phases) and :mod:`.solver` (:func:`solve`).
"""

from .knots import knot_times
from .objective import KnotObjective
from .options import DEFAULT_KNOTS, FAST_MAX_TIME, MAX_KNOTS, SEARCHES, PiecewiseLinearOptions
from .solver import solve
from .start import FELL_BACK

__all__ = [
    "DEFAULT_KNOTS",
    "FAST_MAX_TIME",
    "FELL_BACK",
    "MAX_KNOTS",
    "SEARCHES",
    "KnotObjective",
    "PiecewiseLinearOptions",
    "knot_times",
    "solve",
]
