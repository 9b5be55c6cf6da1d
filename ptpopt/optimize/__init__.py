"""The optimiser: :func:`optimize` dispatches to the solver of each law family.

* :mod:`.registry`: law name -> solver and options type;
* :mod:`.run`: the shared options validated, the problem and the reference
  (:func:`~.run.prepare`), what every law's search starts from; the
  reference's check (:func:`~.run.check_reference`) and the
  :class:`Result` built from the search's candidate (:meth:`~.run.Run.result`);
* :mod:`.double_trapezoid`: the paper's law, one folder: the solver, its search
  (coarse grid, polish), the active-set SQP, and the clearance as a
  constraint of the polish where it binds;
* :mod:`.piecewise_linear`: the piecewise-linear added law, one folder: its
  options, knots, objective and constraints, the start and the fast search
  (the direct transcription), SLSQP and the solver;
* :mod:`.budget`: the wall-clock budget of a search (``max_time``);
* :mod:`.result`: :class:`Result`, :class:`Status`, the search's
  :class:`~.result.Candidate` and the one builder.

:func:`optimize` prepares the run, checks the reference once, hands the run to
the law's search (which only searches: it returns a
:class:`~.result.Candidate`, every motion in it through the one validator) and
builds the :class:`Result` once.
"""

from __future__ import annotations

import dataclasses
import time
from typing import Any

from .. import _jit
from .._threads import single_threaded_blas
from ..energy import DEFAULT_NODES, PAPER_MODEL, EnergyModel
from ..exceptions import InvalidInputError
from ..model.robot import Robot
from ..problem import PTPProblem
from .double_trapezoid import DoubleTrapezoidOptions
from .piecewise_linear import PiecewiseLinearOptions
from .registry import LAWS, SOLVERS, LawSolver, available_laws, get_solver
from .result import STATUS_MESSAGES, JointParameters, Result, Status
from .run import check_reference, prepare

__all__ = [
    "LAWS",
    "SOLVERS",
    "STATUS_MESSAGES",
    "DoubleTrapezoidOptions",
    "JointParameters",
    "LawSolver",
    "PiecewiseLinearOptions",
    "Result",
    "Status",
    "available_laws",
    "get_solver",
    "optimize",
]


def law_options_for(solver: LawSolver, law_options: Any) -> Any:
    """The solver's options object: ``law_options``, or the law's defaults.

    Args:
        solver: The law's solver.
        law_options: An instance of ``solver.options_type`` or ``None``.

    Raises:
        InvalidInputError: Options of another law.
    """
    if law_options is None:
        return solver.options_type()
    if not isinstance(law_options, solver.options_type):
        raise InvalidInputError(
            f"law_options for law={solver.name!r} must be a {solver.options_type.__name__}, "
            f"got {law_options!r}"
        )
    return law_options


def optimize(
    robot: Robot | PTPProblem,
    q_start: Any = None,
    q_goal: Any = None,
    *,
    law: str = "double-trapezoid",
    accel_fraction: float | None = None,
    accel_time: float | None = None,
    accel_ratio: float | None = None,
    optimize_stationary: bool = False,
    nodes: int = DEFAULT_NODES,
    collision: Any = True,
    obstacles: Any = None,
    min_clearance: float | None = None,
    energy_model: EnergyModel = PAPER_MODEL,
    law_options: Any = None,
    duration: float | None = None,
) -> Result:
    """Find the minimum-energy motion with the reference's cycle time.

    Args:
        robot: The robot (see :func:`ptpopt.load_robot`), or the move's
            :class:`~ptpopt.PTPProblem` from :func:`ptpopt.build_problem`
            (then without ``q_start``, ``q_goal`` and the move's keywords
            ``accel_fraction``, ``accel_time``, ``accel_ratio``,
            ``optimize_stationary``, ``duration``, which it fixes; the same
            problem can go to :func:`ptpopt.bound.energy_bound`).
        q_start: Start configuration in [rad], shape ``(n_joints,)``.
        q_goal: Goal configuration in [rad], shape ``(n_joints,)``.
        law: Zero-displacement law family (see :func:`available_laws`).
        accel_fraction: ``Ta / T`` of the reference trapezoids; default 1/3.
        accel_time: ``Ta`` in [s] instead of ``accel_fraction``.
        accel_ratio: ``t_alpha`` of the added lobes; default ``Ta / T``.
        optimize_stationary: Also add laws to joints that do not move.
        nodes: Gauss-Legendre nodes per piece of the final energies.
        collision: Check the returned motion for self-collision (and
            obstacles) with :class:`ptpopt.collision.CollisionChecker`:
            ``True`` (default), ``False``, or a checker to use.
        obstacles: Static obstacles for the check: a TOML file or a sequence
            of :class:`ptpopt.collision.Obstacle`.
        min_clearance: Clearance in [m]: the returned motion's distance to
            collision stays greater than it at every instant (certified
            between samples by a bound, see :mod:`ptpopt.collision`).
            Default ``None``: :data:`ptpopt.collision.DEFAULT_CLEARANCE`
            (1 mm); ``0`` means no contact (distance > 0).
        energy_model: How power becomes energy drawn (per-motor resistors as
            in the paper, a shared DC bus, storage, the gearbox direction);
            see :class:`ptpopt.energy.EnergyModel`.
        law_options: The law's own options: a
            :class:`~ptpopt.optimize.DoubleTrapezoidOptions` (the coarse
            grid, sweeps, polish starts and iterations of the paper's law)
            or :class:`~ptpopt.optimize.PiecewiseLinearOptions` (default:
            the law's defaults).
        duration: ``T`` >= the minimum [s]: a speed override (:func:`~ptpopt.build_problem`).

    Drive limits (``peak_torque``, ``max_current``, ``bus_voltage`` of the
    drives) are constraints: penalised in the search, checked exactly on the
    returned motion. A reference that already violates a drive limit or
    collides is returned with ``success=False``, ``status=3``. A candidate
    that fails a check has its added laws scaled towards zero until it
    passes, and the message says so.

    Returns:
        The :class:`Result`; its :class:`Status` says what happened. Bad
        input raises; an optimiser that does not converge returns
        ``status=2`` with the best motion found.

    Raises:
        InvalidInputError: Bad shapes or options, NaN, zero-length move, short
            duration; a problem given together with a keyword it fixes.
        JointLimitViolation: Start or goal outside the joint limits.
    """
    t_start = time.perf_counter()
    solver = get_solver(law)
    options = law_options_for(solver, law_options)
    # BLAS on one thread: faster here, and the same numbers on any core count; the
    # compiled loops' setting and the team's size read once for the whole search
    with single_threaded_blas(), _jit.held():
        run = prepare(
            robot, q_start, q_goal, law=law, accel_fraction=accel_fraction,
            accel_time=accel_time, accel_ratio=accel_ratio,
            optimize_stationary=optimize_stationary, nodes=nodes, collision=collision,
            obstacles=obstacles, min_clearance=min_clearance, energy_model=energy_model,
            t_start=t_start, duration=duration, law_options=options,
        )  # fmt: skip
        found = check_reference(run)
        if found is None:
            found = solver.solve(run, run.law_options)
        else:  # the search did not run
            found = dataclasses.replace(found, options={**found.options, **solver.not_run})
        return run.result(found)
