"""The paper's law: a double trapezoid added to every free joint (paper Sect. 3.1).

The search of ``law="double-trapezoid"``. On a reference that
:func:`ptpopt.optimize.run.check_reference` passed, it runs the search of
:mod:`.search` through its small surface (:class:`~.search.BatchObjective`,
:func:`~.search.search_starts`, :func:`~.search.polish`), then validates the
best candidates exactly and returns the lowest as a
:class:`~ptpopt.optimize.result.Candidate`. When the best candidate comes closer
than the clearance, the clearance becomes a constraint of one more polish
(:mod:`.clearance`) from its scaled-back motion.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np

from ...energy import energy
from ...exceptions import InvalidInputError, PtpoptError
from ...laws import SumLaw
from ...model.robot import without_friction
from ...problem.constraints import SCALE_SLOPE, has_drive_limits, scale_text
from ..result import Candidate, JointParameters, Status
from ..run import Run
from .active_set import Constraints, scaled_to_box
from .clearance import clearance_polish
from .search import BatchObjective, polish, search_starts

GRADIENTS = ("differences", "exact")
"""The polish's gradients (:attr:`DoubleTrapezoidOptions.gradient`)."""


@dataclass(frozen=True)
class DoubleTrapezoidOptions:
    """Options of ``law="double-trapezoid"``: its coarse grid and local polish.

    The piecewise-linear law's thorough search starts from this law's
    optimum, found with its ``planner`` options (the same class).

    Attributes:
        grid: Coarse grid per joint: points in ``alpha`` and in ``u``;
            ``None`` (default): ``(16, 13)`` with one free joint (plus fine
            values of ``u`` near 0), ``(12, 9)`` with more (each joint is
            searched in turn, so the cost grows linearly with N).
        sweeps: Passes of the per-joint coarse search over the joints.
        polish_starts: Grid minima the local polish starts from; ``None``
            (default): 3 with one free joint, 1 with more. With several free
            joints and ``polish_starts >= 2``, the grid's best minimum
            (with friction, and the frictionless optimum) is polished as
            with 1, the best of the others after a short SQP each is
            polished too, and the lower valid one is kept: never higher than
            one start, about 1.3-1.7x the time (``docs/guide/search.md``).
        maxiter: Iteration limit of each local polish.
        gradient: How the local polish takes its gradients: ``"differences"``
            (default: one-sided differences, ``1 + 2 n_free`` candidates in
            one batch) or ``"exact"`` (from one motion and the RNEA's exact
            vector-Jacobian product, :mod:`~.gradient`; differences where
            it does not apply). Measured, the exact one takes about the
            default's time (ur5, Panda) and ends single moves in other
            local minima, both ways (``docs/performance.md``).
    """

    grid: tuple[int, int] | None = None
    sweeps: int = 2
    polish_starts: int | None = None
    maxiter: int = 200
    gradient: str = "differences"

    def __post_init__(self) -> None:
        """Validate the grid and the counts."""
        if self.grid is not None:
            try:
                na, nu = (int(g) for g in self.grid)
            except (TypeError, ValueError):
                raise InvalidInputError(
                    f"grid must be two integers (alpha, u), got {self.grid!r}"
                ) from None
            if na < 2 or nu < 3:
                raise InvalidInputError(f"grid must be at least (2, 3), got {self.grid}")
            object.__setattr__(self, "grid", (na, nu))
        for name, low in (("sweeps", 1), ("polish_starts", 1), ("maxiter", 1)):
            val = getattr(self, name)
            if val is None and name == "polish_starts":
                continue
            if isinstance(val, bool) or not isinstance(val, (int, np.integer)) or val < low:
                raise InvalidInputError(f"{name} must be an integer >= {low}, got {val!r}")
        if self.gradient not in GRADIENTS:
            raise InvalidInputError(
                f"gradient must be one of {', '.join(GRADIENTS)}, got {self.gradient!r}"
            )

    def resolved(self, problem: Any) -> DoubleTrapezoidOptions:
        """These options with the defaults that depend on the free joints filled in."""
        single = len(problem.free) <= 1
        grid = self.grid if self.grid is not None else (16, 13) if single else (12, 9)
        starts = self.polish_starts
        starts = starts if starts is not None else 3 if single else 1
        return dataclasses.replace(self, grid=grid, polish_starts=starts)

    @property
    def planner(self) -> DoubleTrapezoidOptions:
        """The double-trapezoid search's options: these."""
        return self

    def search_recorded(self) -> dict[str, Any]:
        """The search's entries of :attr:`Result.options` (for either law)."""
        return {
            "grid": None if self.grid is None else list(self.grid),
            "sweeps": self.sweeps,
            "polish_starts": self.polish_starts,
            "maxiter": self.maxiter,
            "gradient": self.gradient,
        }

    def recorded(self) -> dict[str, Any]:
        """The law's own entries of :attr:`Result.options` (none beyond the search's)."""
        return {}


def nothing_to_add(problem: Any) -> str | None:
    """Why no joint can carry an added law (every moving joint a bottleneck), or ``None``."""
    if problem.free:
        return None
    if len(problem.bottleneck) > 1:
        return "every moving joint is at its speed limit (all are bottlenecks)"
    return "no joint other than the bottleneck moves"


def _best_valid(
    run: Run, obj: BatchObjective, C: np.ndarray, n_starts: int
) -> tuple[Any, list[str]]:
    """The lowest candidate that passes every check (scaled back if needed)."""
    problem = run.problem
    E = obj(C, run.settings.nodes)
    order = np.argsort(E)
    run.nfev = obj.nfev
    best = None
    polished = False
    notes: list[str] = []
    for rank, i in enumerate(order[: max(3, n_starts)]):
        if polished and E[i] >= best[1].total:  # type: ignore[index]
            break  # after the clearance polish: no higher candidate can win
        alpha, h1 = (arr[0] for arr in obj.parameters(C[i][None]))
        found = run.validator.validate(
            problem.trajectory(alpha, h1),
            lambda s, alpha=alpha, h1=h1: problem.trajectory(alpha, h1 * s),
            None if best is None else best[1].total,  # a scale-back that cannot win stops early
            SCALE_SLOPE * sum(j.total + j.braking for j in run.ref.joints),  # ∫|P|, >= 0
        )
        if found.trajectory is None:
            continue
        note = ""
        if found.issue:
            note = (
                f"the unconstrained optimum failed a check ({found.issue}); "
                f"returned its added laws scaled by {scale_text(found.scale)}, "
                "which pass every check"
            )
        if note and rank == 0:
            notes.append(note)
        if best is None or found.breakdown.total < best[1].total:
            best = (found.trajectory, found.breakdown, found.min_distance, alpha, note, C[i])
        if note and rank == 0 and found.clearance_only:
            # the clearance as a constraint, from the scaled-back motion; then only
            # candidates whose search energy is lower still are tried
            better = _clearance_constrained(run, obj, alpha, h1 * found.scale, found.issue)
            if better is not None and better[1].total < best[1].total:
                best, polished = better, True
                notes[:1] = [best[4]]
                continue
        if not note:  # the lowest candidate that passes as it is: the others are higher
            break
    return best, notes


def _clearance_constrained(
    run: Run, obj: BatchObjective, alpha: np.ndarray, h1: np.ndarray, issue: str
) -> tuple[Any, ...] | None:
    """The clearance polish (:mod:`.clearance`) from a scaled-back motion, validated."""
    problem, s = run.problem, run.settings
    cons = Constraints.of(problem)
    x0 = scaled_to_box(obj, cons, cons.scale(alpha[None], h1[None]))[0]
    try:
        out = clearance_polish(run, obj, x0, s.nodes, run.ref.total)
    except (PtpoptError, ValueError):  # e.g. SLSQP refusing a non-finite value
        return None
    if out.samples == 0 or not np.all(np.isfinite(out.x)):
        return None
    a1, b1 = (arr[0] for arr in obj.parameters(out.x[None]))
    found = run.validator.validate(
        problem.trajectory(a1, b1),
        lambda f: problem.trajectory(alpha + f * (a1 - alpha), h1 + f * (b1 - h1)),
    )
    if found.trajectory is None:
        return None
    a_kept = alpha + found.scale * (a1 - alpha)  # the returned motion's, scaled back or not
    run.nit += out.nit
    note = (
        f"the unconstrained optimum failed a check ({issue}); the clearance was then a "
        f"constraint of the search at {out.samples} times ({out.nit} SLSQP iterations)"
    )
    if found.issue:
        scaled = scale_text(found.scale)
        note += f", and its end point was scaled back by {scaled} towards its start"
    x_kept = scaled_to_box(
        obj, cons, cons.scale(a_kept[None], (h1 + found.scale * (b1 - h1))[None])
    )
    return (found.trajectory, found.breakdown, found.min_distance, a_kept, note, x_kept[0])


def _parameters(run: Run, traj: Any, alpha: np.ndarray) -> tuple[np.ndarray, tuple]:
    """``h1`` of the returned motion's added laws, and the :class:`JointParameters`."""
    problem = run.problem
    h1 = np.array(
        [
            law.added.h1 if isinstance(law, SumLaw) else 0.0
            for law in (traj.laws[k] for k in problem.free)
        ]
    )
    params = []
    for f, k in enumerate(problem.free):
        lb, ub = problem.h1_bounds(k, np.array(alpha[f]))
        params.append(
            JointParameters(
                problem.robot.joint_names[k],
                float(alpha[f]),
                float(h1[f]),
                float(h1[f] * alpha[f] / (problem.duration - alpha[f])),
                (float(lb), float(ub)),
            )
        )
    return h1, tuple(params)


def _frictionless_optimum(run: Run, obj: BatchObjective, o: DoubleTrapezoidOptions) -> np.ndarray:
    """The optimum of the same search without friction, in box coordinates ``(nf, 2)``.

    With several free joints it is always the one-start search's (whatever
    ``polish_starts``), so the first polish of :func:`solve` starts where it
    does with one start.

    A start (so also a candidate) of the search with friction: its result is
    then never worse, under friction, than the frictionless optimum (the
    friction surface has its own minima, and the coarse grid can miss the
    basin the frictionless one lies in: Panda move 1 of
    ``dev/bench/friction_savings.py``, 5.62 % against 5.78 %). Its checks use
    the exact model with friction; its ranking the frictionless energy.
    """
    problem, s = run.problem, run.settings
    blind = BatchObjective(problem, penalty=obj.penalty, model=obj.model)
    blind.drives = obj.drives.without_friction()
    blind.exact_gradient = obj.exact_gradient
    # the frictionless run's own scale (its tolerances and penalty): the same search as it
    frictionless = dataclasses.replace(problem.robot, drives=without_friction(problem.robot.drives))
    blind.e_ref = energy(frictionless, problem.reference, model=obj.model).total
    na, nu = o.grid  # type: ignore[misc]
    starts = search_starts(blind, len(problem.free), na, nu, o.sweeps, o.polish_starts)
    if len(problem.free) > 1:  # one polish, as with polish_starts=1: the same start as it
        starts = starts[:1]
    candidates, nit, *_ = polish(blind, starts, s.nodes, blind.e_ref, o.maxiter, kink_rounds=0)
    C = np.stack(candidates)
    run.nit += nit
    # the lowest candidate that passes the checks, as the frictionless run returns it (its
    # lowest one can fail a check: Panda move 6, whose friction search then missed the basin)
    best, _ = _best_valid(run, blind, C, len(starts))
    obj.nfev += blind.nfev
    return best[5] if best is not None else C[int(np.argmin(blind(C, s.nodes)))]


def solve(run: Run, options: DoubleTrapezoidOptions | None = None) -> Candidate:
    """Minimum-energy double trapezoids on the free joints of ``run.problem``.

    Args:
        run: The prepared run (see :func:`ptpopt.optimize.run.prepare`), whose
            reference :func:`~ptpopt.optimize.run.check_reference` passed.
        options: The law's own options (default :class:`DoubleTrapezoidOptions`).

    Returns:
        The :class:`~ptpopt.optimize.result.Candidate` (status 0, 1 or 2).
    """
    why = nothing_to_add(run.problem)
    if why is not None:
        return run.kept(f"reference kept: {why}")
    problem, s = run.problem, run.settings
    o = (options if options is not None else DoubleTrapezoidOptions()).resolved(problem)
    e_ref = run.ref.total
    obj = BatchObjective(problem, penalty=has_drive_limits(problem.robot), model=s.energy_model)
    obj.e_ref = e_ref
    obj.exact_gradient = o.gradient == "exact"
    na, nu = o.grid  # type: ignore[misc]
    starts = search_starts(obj, len(problem.free), na, nu, o.sweeps, o.polish_starts)
    first = 1  # several free joints: the first polish's starts (see polish)
    if obj.drives.has_friction:
        fl = _frictionless_optimum(run, obj, o)[None]
        if len(problem.free) > 1:  # the grid's best minimum and the frictionless optimum
            starts, first = np.concatenate([starts[:1], fl, starts[1:]]), 2
        else:
            starts = np.concatenate([starts, fl])
    candidates, nit, ends = polish(obj, starts, s.nodes, e_ref, o.maxiter, first=first)
    run.nit += nit
    # after a second polish every candidate may be checked: the lowest ones can all
    # fail a check the search does not see, and the first polish's must stay in reach
    window = len(starts) if len(ends) == 1 else len(candidates)
    best, notes = _best_valid(run, obj, np.stack(candidates), window)
    if best is None or best[1].total >= e_ref:
        why = "no added law lowers the energy of this move"
        if notes:
            why += " within the limits (" + "; ".join(notes) + ")"
        return run.kept(f"reference kept: {why}")
    traj, opt_breakdown, dist, alpha, note, x_best = best
    # the status, messages and certificate are of the polish whose point was
    # returned (else the first's); the certificate speaks of the polished point
    # only, not of another candidate or of a motion scaled back by a check
    mine = [e for e in ends if np.array_equal(x_best, e.certificate.x)]
    end = mine[0] if mine else ends[0]
    converged, messages, cert = end.converged, end.messages, end.certificate
    certified = not note and np.array_equal(x_best, cert.x)
    h1, params = _parameters(run, traj, alpha)
    message = "optimised"
    if note:
        message += "; " + note
    if not converged:
        message += "; local polish stopped early: " + "; ".join(messages)
    return Candidate(
        traj,
        opt_breakdown,
        dist,
        Status.OPTIMISED if converged else Status.STOPPED_EARLY,
        message,
        np.column_stack([alpha, h1]).ravel(),
        run.nit,
        obj.nfev,
        run.options,
        parameters=params,
        certificate=cert.as_dict() if certified else None,
    )
