"""What every law's search starts from, and what turns its candidate into the Result.

:func:`prepare` turns the arguments of :func:`ptpopt.optimize` that every law
shares into a :class:`Run`: the :class:`~ptpopt.problem.PTPProblem`, the
reference's energy, the collision checker, the candidate validator and the
options recorded in :attr:`Result.options`. It is called once per
:func:`ptpopt.optimize` call; solvers never build the problem again.
:func:`check_reference` then checks the reference, once, before any law
searches; a law's search returns a :class:`~.result.Candidate`, and
:meth:`Run.result` builds the :class:`~.result.Result` from it.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..collision import DEFAULT_CLEARANCE, clearance_issue, collision_checker
from ..energy import DEFAULT_NODES, PAPER_MODEL, EnergyBreakdown, EnergyModel, energy
from ..exceptions import InvalidInputError
from ..model.robot import Robot
from ..problem import PTPProblem, as_problem
from ..problem.constraints import CandidateValidator, drive_violations
from .result import Candidate, Result, Status, build_result

ENERGY_ATOL_OF_REF = 1e-7
"""Absolute tolerance of every energy of a run, as a fraction of the reference's (the
contract is 1e-6 of E_ref on any move; ``dev/contract/fuzz.py`` counts it)."""


@dataclass(frozen=True)
class SearchSettings:
    """The search options every law shares, validated.

    Attributes:
        nodes: Gauss-Legendre nodes per piece of the final energies.
        min_clearance: Distance in [m] the returned motion stays above at
            every instant (``None`` given: :data:`~ptpopt.collision.DEFAULT_CLEARANCE`).
        energy_model: The :class:`~ptpopt.energy.EnergyModel`.
    """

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
        law_options: The law's options, defaults for this problem filled in.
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
    law_options: Any = None
    distance_ref: float | None = None
    nit: int = 0
    nfev: int = 0

    def kept(
        self, message: str, success: bool = True, status: int = Status.REFERENCE_KEPT
    ) -> Candidate:
        """The reference motion as the candidate (nothing improves on it, or it is invalid)."""
        return Candidate(
            self.problem.reference,
            self.ref,
            self.distance_ref,
            status,
            message,
            np.zeros(0),
            self.nit,
            self.nfev,
            self.options,
            success=success,
        )

    def result(self, found: Candidate) -> Result:
        """The :class:`Result` of this run with the candidate ``found``.

        Raises:
            RuntimeError: ``found`` is neither the reference nor a motion that
                passed this run's validator (a defect of the law's search, not
                bad input: never a silently unchecked trajectory).
        """
        if found.optimal is not self.problem.reference and not self.validator.passed(found.optimal):
            raise RuntimeError(
                f"internal error: the {self.options.get('law')} search returned a motion "
                "that did not pass the exact checks; please report it"
            )
        return build_result(
            self.problem, self.ref, found, t_start=self.t_start, distance_ref=self.distance_ref
        )


EFFORT_HINT = (
    "; a longer move (optimize(duration=...), a program's --cycle-time) keeps the URDF's "
    "<limit effort>; effort_limits=False (--no-effort-limits) ignores it"
)
"""What a reference over a URDF effort limit can do about it (its message ends so)."""


def check_reference(run: Run) -> Candidate | None:
    """The reference as an invalid candidate (status 3) when it breaks a limit, else ``None``.

    Checked once per :func:`ptpopt.optimize` call, before any law's search:
    acceleration limits, drive limits, and the clearance (which also sets
    ``run.distance_ref``).
    """
    problem, robot = run.problem, run.problem.robot
    if robot.acceleration_limit is not None:  # built within them: a guard, not a search
        broken = [i for i in problem.violations(problem.reference) if "acceleration" in i]
        if broken:
            return run.kept(
                "the reference motion breaks an acceleration limit: " + "; ".join(broken),
                success=False,
                status=Status.REFERENCE_INVALID,
            )
    bad_ref = drive_violations(robot, run.ref)
    if bad_ref:
        return run.kept(
            "the reference motion already violates a drive limit: "
            + "; ".join(bad_ref)
            + (EFFORT_HINT if any("effort limit" in b for b in bad_ref) else ""),
            success=False,
            status=Status.REFERENCE_INVALID,
        )
    if run.checker is not None:
        clearance = run.settings.min_clearance
        issue, run.distance_ref = clearance_issue(run.checker, problem.reference, clearance)
        if issue:
            return run.kept(
                f"the reference motion collides or comes closer than the clearance "
                f"{clearance:g} m: {issue}",
                success=False,
                status=Status.REFERENCE_INVALID,
            )
    return None


def _settings(nodes: Any, min_clearance: Any, energy_model: Any) -> SearchSettings:
    """Validate the shared options."""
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
    return SearchSettings(nodes, min_clearance, energy_model)


def _recorded_options(
    law: str,
    problem: PTPProblem,
    s: SearchSettings,
    optimize_stationary: bool,
    collision: Any,
    law_options: Any,
) -> dict[str, Any]:
    """The options written to :attr:`Result.options` (and the CLI's JSON): the shared
    ones, the double-trapezoid search's (either law's: the piecewise-linear law's
    planner) and the law's own."""
    robot, model = problem.robot, s.energy_model
    return {
        "law": law,
        "accel_fraction": problem.accel_time / problem.duration,
        "accel_time": problem.accel_time,
        "accel_ratio": problem.accel_ratio,
        "optimize_stationary": optimize_stationary,
        **law_options.planner.search_recorded(),
        "nodes": s.nodes,
        "gravity": robot.gravity.tolist(),
        "rotor_model": robot.rotor_model,
        "collision": collision is not False and collision is not None,
        "energy_model": dict(model.__dict__) if isinstance(model, EnergyModel) else str(model),
        "min_clearance": s.min_clearance,
        "chain": robot.chain_record(),
        **law_options.recorded(),
    }


def prepare(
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
    t_start: float | None = None,
    duration: float | None = None,
    law_options: Any,
) -> Run:
    """Build the problem, validate the shared options, evaluate the reference.

    Arguments as :func:`ptpopt.optimize` (a :class:`~ptpopt.problem.PTPProblem`
    in place of ``robot, q_start, q_goal`` and the move's keywords, or not).
    ``law_options``, the law's options object (see
    :mod:`~ptpopt.optimize.registry`), get their defaults for the problem
    filled in (:attr:`Run.law_options`) and are recorded in :attr:`Run.options`.

    Raises:
        InvalidInputError: Bad shapes or options, NaN, zero-length move, a
            reference whose energy is not finite, a problem given together
            with a keyword it fixes.
        JointLimitViolation: Start or goal outside the joint limits.
    """
    t0 = time.perf_counter() if t_start is None else t_start
    problem = as_problem(
        robot,
        q_start,
        q_goal,
        accel_fraction=accel_fraction,
        accel_time=accel_time,
        accel_ratio=accel_ratio,
        optimize_stationary=optimize_stationary,
        duration=duration,
    )
    settings = _settings(nodes, min_clearance, energy_model)
    robot = problem.robot
    law_options = law_options.resolved(problem)
    options = _recorded_options(
        law, problem, settings, problem.optimize_stationary, collision, law_options
    )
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
    return Run(problem, ref, settings, options, t0, checker, validator, law_options)
