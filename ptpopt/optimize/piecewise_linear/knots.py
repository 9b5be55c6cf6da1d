"""The knots of the piecewise-linear law, and the motion a set of knot velocities makes.

Shared by both searches of ``law="piecewise-linear"``: the thorough one
(:mod:`.slsqp`) and the fast one (:mod:`.fast`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ...energy import EnergyBreakdown
from ...laws import SumLaw, Trajectory
from ...laws.piecewise_linear import PiecewiseLinearLaw
from ...problem import PTPProblem
from ..result import Candidate, Status

RAMP = 1.0 / 120.0
"""Extra knots at this fraction of ``T`` from 0, ``T``, ``Ta`` and ``T - Ta``: steep ramps there."""

KNOT_MERGE = 1e-6
"""Knots closer than this fraction of ``T`` are merged (the first kept wins)."""


def knot_times(duration: float, accel_time: float, knots: int, extra: Any = ()) -> np.ndarray:
    """Interior knots: ``Ta``, ``T - Ta``, then ``extra``, then ``knots`` uniform points.

    A candidate closer than :data:`KNOT_MERGE` ``T`` to a knot already kept is
    dropped, so the reference's breakpoints and ``extra`` stay exact.

    Args:
        duration: ``T`` in [s].
        accel_time: ``Ta`` in [s].
        knots: Number of uniform interior knots, ``>= 0``.
        extra: Further times in [s] to include (e.g. breakpoints of a law
            that must be representable).

    Returns:
        Sorted interior knot times in [s].
    """
    T = float(duration)
    Ta = float(accel_time)
    d = RAMP * T
    ramps = [d, T - d, Ta - d, Ta + d, T - Ta - d, T - Ta + d] if d > 0 else []
    ramps = [t for t in ramps if 0.0 < t < T]  # Ta < T/120: no ramp knot before 0
    cands = [Ta, T - Ta, *np.ravel(extra), *ramps, *np.linspace(0, T, knots + 2)[1:-1]]
    kept = [0.0, T]
    for t in cands:
        t = float(t)
        if min(abs(t - k) for k in kept) > KNOT_MERGE * T:
            kept.append(t)
    return np.array(sorted(kept)[1:-1])


def trajectory_from_knots(
    problem: PTPProblem, joints: tuple[int, ...], knots: np.ndarray, W: np.ndarray
) -> Trajectory:
    """The executed trajectory: reference plus a piecewise-linear law on ``joints``.

    Args:
        problem: The PTP problem.
        joints: Joint indices that carry an added law.
        knots: Interior knot times in [s].
        W: Knot velocities in [rad/s], shape ``(len(joints), K)``; each row
            is projected onto zero displacement (a rounding-level change).
    """
    laws: list[Any] = list(problem.reference.laws)
    for f, k in enumerate(joints):
        if np.any(W[f] != 0.0):
            added = PiecewiseLinearLaw.from_values(problem.duration, knots, W[f])
            laws[k] = SumLaw(problem.base(k), added)
    return Trajectory(problem.robot.joint_names, tuple(laws))


def added_velocities(
    traj: Trajectory, problem: PTPProblem, joints: tuple[int, ...], knots: np.ndarray
) -> np.ndarray:
    """Added knot velocities [rad/s] of ``traj``, ``(len(joints), K)`` (zeros: nothing added)."""
    out = np.zeros((len(joints), knots.size))
    for f, k in enumerate(joints):
        law = traj.laws[k]
        if isinstance(law, SumLaw):
            out[f] = law.added.velocities  # type: ignore[attr-defined]
    return out


def knots_candidate(
    problem: PTPProblem,
    found: tuple[Trajectory, EnergyBreakdown, float | None],
    joints: tuple[int, ...],
    tk: np.ndarray,
    converged: bool,
    message: str,
    counts: tuple[int, int],
    options: dict[str, Any],
) -> Candidate:
    """The :class:`~ptpopt.optimize.result.Candidate` of a motion on the knots ``tk``:
    ``found = (trajectory, breakdown, smallest distance)``, ``counts = (iterations,
    energy evaluations)``; ``x`` the added knot velocities, joint by joint."""
    traj, breakdown, dist = found
    options["knot_times"] = tk.tolist()
    return Candidate(
        traj,
        breakdown,
        dist,
        Status.OPTIMISED if converged else Status.STOPPED_EARLY,
        message,
        added_velocities(traj, problem, joints, tk).ravel(),
        counts[0],
        counts[1],
        options,
        free=tuple(problem.robot.joint_names[k] for k in joints),
    )
