"""The search of ``law="piecewise-linear"``: the thorough one, or the fast one first."""

from __future__ import annotations

import dataclasses
import logging
from typing import Any

import numpy as np

from ...energy import PAPER_MODEL, EnergyModel
from ...problem import PTPProblem
from ...problem.constraints import has_drive_limits, scale_text
from .. import double_trapezoid
from ..budget import OutOfTime, time_limit
from ..result import Candidate, Status
from ..run import Run
from .fast import THOROUGH, solve_fast
from .knots import knot_times, knots_candidate, trajectory_from_knots
from .objective import KnotObjective
from .options import FAST_MAX_TIME, PiecewiseLinearOptions
from .slsqp import solve_phase
from .start import FELL_BACK, starts_on_knots, transcription_starts

LOG = logging.getLogger("ptpopt")
"""Where a hand-over from the fast to the thorough search is announced (INFO)."""


THOROUGH_STAGES = ("the double-trapezoid optimum", "the piecewise-linear search")
"""What :func:`solve` reports ran out of time, by how far the thorough search got."""


def _search_phases(
    problem: PTPProblem,
    joints: tuple[int, ...],
    tk: np.ndarray,
    W_dt: np.ndarray,
    starts: list[np.ndarray],
    o: PiecewiseLinearOptions,
    e_ref: float,
    nodes: int,
    model: EnergyModel = PAPER_MODEL,
    clear: tuple[Any, float] | None = None,
) -> tuple[list[np.ndarray], int, int, bool, list[str], list[str]]:
    """SLSQP in phases; returns ``(candidates, nit, nfev, converged, messages, notes)``.

    ``notes[i]``: what the search that ended at ``candidates[i]`` imposed.

    With a reshaped bottleneck: the free joints alone (the result is a
    candidate), then all joints from the planner's optimum (measured better
    than from the free joints' optimum, which SLSQP leaves slowly).
    """
    nit, nfev, converged, why = 0, 0, True, []
    phases = [joints]
    if o.reshape_bottleneck and problem.free:
        phases = [tuple(k for k in joints if k in problem.free), joints]
    candidates: list[np.ndarray] = list(starts)
    notes = [""] * len(starts)
    for phase in phases:
        sub = [joints.index(k) for k in phase]
        found, it, ok, msgs, nf, more = solve_phase(
            problem, phase, tk, [W[sub] for W in starts], o.slsqp_maxiter, o.ftol, e_ref, nodes,
            model, clear,
        )  # fmt: skip
        nit, nfev, converged, why = nit + it, nfev + nf, converged and ok, why + msgs
        notes += more
        for W in found:
            full = np.zeros_like(W_dt)
            full[sub] = W
            candidates.append(full)
    return candidates, nit, nfev, converged, why, notes


def solve(run: Run, options: PiecewiseLinearOptions | None = None) -> Candidate:
    """Minimum-energy piecewise-linear added laws, from the double-trapezoid optimum.

    Args:
        run: The prepared run (see :func:`ptpopt.optimize.run.prepare`), whose
            reference :func:`~ptpopt.optimize.run.check_reference` passed.
        options: The law's options (default :class:`PiecewiseLinearOptions`).

    Returns:
        The :class:`~ptpopt.optimize.result.Candidate`, with ``x`` the flat knot velocities [rad/s]
        (joint by joint, in the order of :attr:`Result.free`),
        ``parameters=()``, ``options["knot_times"]`` the knots in [s], and
        ``optimal`` a :class:`Trajectory` of :class:`SumLaw` (reference
        trapezoid plus :class:`PiecewiseLinearLaw`). Never worse than the
        double-trapezoid planner: if the search does not improve on it, its
        result is returned (``message`` says so).
    """
    o = options if options is not None else PiecewiseLinearOptions()
    budget = o.max_time if o.max_time is not None else FAST_MAX_TIME if o.search == "fast" else None
    reached: dict[str, Any] = {"stage": "the fast search" if o.search == "fast" else None}
    with time_limit(budget):
        try:
            return _solve(run, o, reached)
        except OutOfTime:
            pass
    base = reached.get("base")
    what = f"time limit of {budget:g} s reached in {reached['stage'] or THOROUGH_STAGES[0]}"
    if reached.get("handed_over"):
        what += f" (after the fast search handed over: {reached['handed_over']})"
    opts = {**run.options, "time_limit_reached": reached["stage"]}
    if base is not None and base.success and base.status != Status.REFERENCE_KEPT:
        return dataclasses.replace(
            base,
            status=Status.TIME_LIMIT,
            message=f"{what}; returned the double-trapezoid optimum",
            options={**base.options, **opts},
        )
    res = run.kept(f"{what}; returned the reference", status=Status.TIME_LIMIT)
    return dataclasses.replace(res, options={**res.options, **opts})


def _solve(run: Run, o: PiecewiseLinearOptions, reached: dict[str, Any]) -> Candidate:
    """:func:`solve` within its budget; ``reached`` says how far it got."""
    if o.search == "fast":
        fast, handed_over, (nit, nfev) = solve_fast(run, o)
        if fast is not None:
            return fast
        reached["handed_over"] = handed_over
        LOG.info("%s: the thorough search runs", handed_over.removesuffix("; " + THOROUGH))
        res = _thorough(run, o, reached)
        return dataclasses.replace(
            res,
            message=f"{res.message}; {handed_over}",
            nit=res.nit + nit,
            nfev=res.nfev + nfev,
            options={**res.options, "fast_search_used": False},
        )
    return _thorough(run, o, reached)


def _thorough(
    run: Run, o: PiecewiseLinearOptions, reached: dict[str, Any] | None = None
) -> Candidate:
    """The thorough search (see :func:`solve`)."""
    reached = {} if reached is None else reached
    reached["stage"] = THOROUGH_STAGES[0]
    base = double_trapezoid.solve(run, o.planner)
    reached.update(stage=THOROUGH_STAGES[1], base=base)
    opts = {**base.options, "transcription_start_used": False}

    def planner_result(note: str) -> Candidate:
        return dataclasses.replace(base, options=opts, message=f"{base.message}; {note}")

    problem = run.problem
    robot, nodes = problem.robot, run.settings.nodes
    joints = tuple(sorted(problem.free + (problem.bottleneck if o.reshape_bottleneck else ())))
    if not joints:
        return planner_result("no joint can carry a piecewise-linear law")
    extra = [law.breakpoints[1:-1] for law in base.optimal.laws] if o.include_breakpoints else []
    extra_knots = np.concatenate([[], *extra])
    tk = knot_times(problem.duration, problem.accel_time, int(o.knots), extra_knots)
    e_ref = run.ref.total
    W_dt, starts = starts_on_knots(base, problem, joints, tk, o)
    model = run.settings.energy_model
    starts, start_note = transcription_starts(problem, joints, tk, o, base, model, starts)
    opts["transcription_start_used"] = bool(start_note) and not start_note.endswith(FELL_BACK)
    clear = None if run.checker is None else (run.checker, run.settings.min_clearance)
    candidates, nit, nf, converged, why, notes = _search_phases(
        problem, joints, tk, W_dt, starts, o, e_ref, nodes, model, clear
    )
    nfev = base.nfev + nf
    obj = KnotObjective(problem, joints, tk, penalty=has_drive_limits(robot), model=model)
    obj.e_ref = e_ref
    E = obj(np.stack(candidates), nodes)
    nfev += obj.nfev
    found, won = _lowest_valid(run, joints, tk, W_dt, candidates, E)
    imposed = notes[won]
    note = ""
    if found.issue:
        note = (
            f"the piecewise-linear optimum failed a check ({found.issue}); returned the point "
            f"{scale_text(found.scale)} of the way to it from the double-trapezoid optimum"
        )
    traj, breakdown = found.trajectory, found.breakdown
    if traj is None or breakdown.total >= base.energy:
        why_not = note or "the piecewise-linear search did not improve on the double trapezoid"
        return dataclasses.replace(planner_result(why_not), nit=base.nit + nit, nfev=nfev)
    message = f"optimised (piecewise-linear law, {tk.size} interior knots)"
    if start_note:
        message += "; " + start_note
    if imposed:
        message += "; " + imposed
    if note:
        message += "; " + note
    if not converged:
        message += "; SLSQP stopped early: " + "; ".join(why)
    found_at = (traj, breakdown, found.min_distance)
    return knots_candidate(
        problem, found_at, joints, tk, converged, message, (base.nit + nit, nfev), opts
    )


def _lowest_valid(
    run: Run,
    joints: tuple[int, ...],
    tk: np.ndarray,
    W_dt: np.ndarray,
    candidates: list[np.ndarray],
    E: np.ndarray,
) -> tuple[Any, int]:
    """The validated motion of the candidates, lowest energy first, that draws the least.

    A candidate that fails a check is scaled back towards the planner's
    optimum ``W_dt``; the next one is then validated too, until one passes as
    it is (e.g. the transcription's start, lower but colliding, before the
    search's result with the clearance imposed). Returns the
    :class:`~ptpopt.problem.constraints.Validated` kept and its candidate's index
    (non-finite candidates are skipped; with none finite, the planner's
    optimum ``W_dt`` stands in).
    """
    problem, best, found, won = run.problem, None, None, 0
    for i in (int(i) for i in np.argsort(E)):
        W = candidates[i]
        if not (np.isfinite(E[i]) and np.all(np.isfinite(W))):
            continue
        found = run.validator.validate(
            trajectory_from_knots(problem, joints, tk, W),
            lambda s, W=W: trajectory_from_knots(problem, joints, tk, W_dt + s * (W - W_dt)),
        )
        if found.trajectory is not None and (
            best is None or found.breakdown.total < best.breakdown.total
        ):
            best, won = found, i
        if not found.issue:
            break
    if best is None and found is None:  # nothing finite: the planner's optimum itself
        found = run.validator.validate(
            trajectory_from_knots(problem, joints, tk, W_dt),
            lambda s: trajectory_from_knots(problem, joints, tk, s * W_dt),
        )
    return (best, won) if best is not None else (found, won)
