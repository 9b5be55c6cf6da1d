"""What every law's solver starts from: the validated options, the problem, the reference.

:func:`prepare` turns the arguments of :func:`ptpopt.optimize` that every law
shares into a :class:`Run`: the :class:`~ptpopt.problem.PTPProblem`, the
reference's energy, the collision checker, the candidate validator and the
options recorded in :attr:`Result.options`. It is called once per
:func:`ptpopt.optimize` call; solvers never build the problem again.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..collision import DEFAULT_CLEARANCE, collision_checker
from ..energy import DEFAULT_NODES, PAPER_MODEL, EnergyBreakdown, EnergyModel, energy
from ..exceptions import InvalidInputError
from ..model.robot import Robot
from ..problem import PTPProblem, build_problem
from ..problem.constraints import CandidateValidator
from .result import Result, Status, build_result

ENERGY_ATOL_OF_REF = 1e-7
"""Absolute tolerance of every energy of a run, as a fraction of the reference's (the
contract is 1e-6 of E_ref on any move; ``dev/contract/fuzz.py`` counts it)."""


@dataclass(frozen=True)
class SearchSettings:
    """The search options every law shares, validated.

    Attributes:
        grid: Coarse grid per joint: points in ``alpha`` and in ``u``.
        sweeps: Passes of the per-joint coarse search over the joints.
        polish_starts: Grid minima the local polish starts from.
        maxiter: Iteration limit of each local polish.
        nodes: Gauss-Legendre nodes per piece of the final energies.
        min_clearance: Distance in [m] the returned motion stays above at
            every instant (``None`` given: :data:`~ptpopt.collision.DEFAULT_CLEARANCE`).
        energy_model: The :class:`~ptpopt.energy.EnergyModel`.
    """

    grid: tuple[int, int]
    sweeps: int
    polish_starts: int
    maxiter: int
    nodes: int
    min_clearance: float
    energy_model: EnergyModel


@dataclass
class Run:
    """One optimisation in progress: what solvers, validation and early returns share.

    Attributes:
        problem: The PTP problem.
        ref: Energy breakdown of the reference.
        settings: The shared search settings.
        options: The options recorded in :attr:`Result.options`.
        t_start: ``time.perf_counter()`` at the start of the call.
        checker: The collision checker, or ``None``.
        validator: The :class:`~ptpopt.problem.constraints.CandidateValidator`.
        distance_ref: Smallest distance along the reference [m] once checked.
        nit: Iterations so far.
        nfev: Energy evaluations so far.
    """

    problem: PTPProblem
    ref: EnergyBreakdown
    settings: SearchSettings
    options: dict[str, Any]
    t_start: float
    checker: Any
    validator: CandidateValidator
    distance_ref: float | None = None
    nit: int = 0
    nfev: int = 0

    def reference(
        self, message: str, success: bool = True, status: int = Status.REFERENCE_KEPT
    ) -> Result:
        """The reference motion as the result (nothing improves on it, or it is invalid)."""
        return build_result(
            self.problem,
            self.ref,
            self.problem.reference,
            self.ref,
            success=success,
            status=status,
            message=message,
            x=np.zeros(0),
            parameters=(),
            nit=self.nit,
            nfev=self.nfev,
            options=self.options,
            t_start=self.t_start,
            distance_ref=self.distance_ref,
            distance_opt=self.distance_ref,
        )


def _settings(
    problem: PTPProblem,
    grid: Any,
    sweeps: int,
    polish_starts: int | None,
    maxiter: int,
    nodes: Any,
    min_clearance: Any,
    energy_model: Any,
) -> SearchSettings:
    """Validate the shared options; defaults that depend on the free joints filled in."""
    if isinstance(nodes, bool) or not isinstance(nodes, (int, np.integer)) or nodes < 2:
        raise InvalidInputError(f"nodes must be an integer >= 2, got {nodes!r}")
    if min_clearance is None:
        min_clearance = DEFAULT_CLEARANCE
    if not (
        isinstance(min_clearance, (int, float))
        and np.isfinite(min_clearance)
        and min_clearance >= 0
    ):
        raise InvalidInputError(
            f"min_clearance must be a finite distance >= 0 m, got {min_clearance!r}"
        )
    single = len(problem.free) <= 1
    if grid is None:
        grid = (16, 13) if single else (12, 9)
    if polish_starts is None:
        polish_starts = 3 if single else 1
    try:
        na, nu = (int(g) for g in grid)
    except (TypeError, ValueError):
        raise InvalidInputError(f"grid must be two integers (alpha, u), got {grid!r}") from None
    if na < 2 or nu < 3:
        raise InvalidInputError(f"grid must be at least (2, 3), got {grid}")
    return SearchSettings(
        (na, nu), sweeps, polish_starts, maxiter, nodes, min_clearance, energy_model
    )


def _recorded_options(
    law: str,
    problem: PTPProblem,
    s: SearchSettings,
    optimize_stationary: bool,
    collision: Any,
) -> dict[str, Any]:
    """The options written to :attr:`Result.options` (and the CLI's JSON)."""
    robot, model = problem.robot, s.energy_model
    return {
        "law": law,
        "accel_fraction": problem.accel_time / problem.duration,
        "accel_time": problem.accel_time,
        "accel_ratio": problem.accel_ratio,
        "optimize_stationary": optimize_stationary,
        "grid": list(s.grid),
        "sweeps": s.sweeps,
        "polish_starts": s.polish_starts,
        "maxiter": s.maxiter,
        "nodes": s.nodes,
        "gravity": robot.gravity.tolist(),
        "rotor_model": robot.rotor_model,
        "collision": collision is not False and collision is not None,
        "energy_model": dict(model.__dict__) if isinstance(model, EnergyModel) else str(model),
        "min_clearance": s.min_clearance,
        "chain": robot.chain_record(),
    }


def prepare(
    robot: Robot,
    q_start: Any,
    q_goal: Any,
    *,
    law: str = "double-trapezoid",
    accel_fraction: float | None = None,
    accel_time: float | None = None,
    accel_ratio: float | None = None,
    optimize_stationary: bool = False,
    grid: tuple[int, int] | None = None,
    sweeps: int = 2,
    polish_starts: int | None = None,
    maxiter: int = 200,
    nodes: int = DEFAULT_NODES,
    collision: Any = True,
    obstacles: Any = None,
    min_clearance: float | None = None,
    energy_model: EnergyModel = PAPER_MODEL,
    t_start: float | None = None,
    duration: float | None = None,
) -> Run:
    """Build the problem, validate the shared options, evaluate the reference.

    Arguments as :func:`ptpopt.optimize`.

    Raises:
        InvalidInputError: Bad shapes or options, NaN, zero-length move, a
            reference whose energy is not finite.
        JointLimitViolation: Start or goal outside the joint limits.
    """
    t0 = time.perf_counter() if t_start is None else t_start
    problem = build_problem(
        robot,
        q_start,
        q_goal,
        accel_fraction=accel_fraction,
        accel_time=accel_time,
        accel_ratio=accel_ratio,
        optimize_stationary=optimize_stationary,
        duration=duration,
    )
    settings = _settings(
        problem, grid, sweeps, polish_starts, maxiter, nodes, min_clearance, energy_model
    )
    options = _recorded_options(law, problem, settings, optimize_stationary, collision)
    if not isinstance(energy_model, EnergyModel):
        raise InvalidInputError(f"energy_model must be an EnergyModel, got {energy_model!r}")
    ref = energy(robot, problem.reference, nodes=nodes, model=energy_model)
    # every energy of this run to ENERGY_ATOL_OF_REF of the reference's, in joules:
    # the default tolerance scales with sum_j ∫|P_j|, which can be far above E_ref
    atol = ENERGY_ATOL_OF_REF * ref.total if np.isfinite(ref.total) and ref.total > 0 else None
    if atol is not None and (ref.error_estimate is None or ref.error_estimate > atol):
        ref = energy(robot, problem.reference, nodes=nodes, model=energy_model, atol=atol)
    if not np.isfinite(ref.total):
        raise InvalidInputError(
            "the reference motion's energy is not finite: its accelerations are too large "
            f"(Ta = {problem.accel_time:.3g} s); use a longer accel_time or accel_fraction"
        )
    checker = collision_checker(robot, collision, obstacles)
    validator = CandidateValidator(
        problem, checker, settings.min_clearance, energy_model, nodes, energy_atol=atol
    )
    return Run(problem, ref, settings, options, t0, checker, validator)
