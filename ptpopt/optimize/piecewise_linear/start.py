"""A start for the piecewise-linear search: the direct transcription, solved by IPOPT.

The direct transcription (:mod:`ptpopt.transcription`, the bound's) moves each joint with a
constant acceleration per mesh interval, i.e. a velocity linear between the
mesh nodes and zero at ``0`` and ``T``: on a mesh whose nodes are among the
law's knots, it is the piecewise-linear law's own family of motions. Solved
with its exact Hessian, IPOPT leaves the double trapezoid's basin where SLSQP
does not (the Panda's move 0 of ``dev/quality/quality.py``: 12.47 J from the
double-trapezoid optimum, 8.37 J from this start, bound 7.98 J), so SLSQP
then only polishes: its energy integral is ptpopt's own (adaptive, exact at
the kinks), the transcription's a two-point Gauss rule per interval.

The start is taken where the transcription models the energy exactly as the
search does: the paper's energy model and drives without inductance.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ...energy import PAPER_MODEL, EnergyModel
from ...exceptions import InvalidInputError, SolverUnavailableError
from ...laws import Trajectory
from ...problem import PTPProblem
from ...transcription.nlp import load_casadi, solve_mesh, split_state
from ..budget import remaining
from ..result import Candidate, Status
from .knots import knot_times
from .options import PiecewiseLinearOptions

START_TOL = 1e-6
"""IPOPT's tolerance for the start (SLSQP polishes after it)."""

START_MAX_ITER = 100
"""IPOPT's iteration limit for the start."""

START_QUAD = 2
"""Gauss-Legendre points per mesh interval of the start's energy integral."""

LIMIT_SCALE = 0.98
"""Drive limits of the start, as a fraction of the drives' (a start on a limit
would make the search's drive-limit penalty active, and its gradient a
finite difference: 24 s instead of 10 s on a Panda move)."""

USABLE = ("Solve_Succeeded", "Solved_To_Acceptable_Level", "Maximum_Iterations_Exceeded")
"""IPOPT statuses whose point is taken as a start (anything else falls back)."""


def unsupported(problem: PTPProblem, model: EnergyModel) -> str | None:
    """Why the transcription cannot give this problem's start (``None``: it can)."""
    if model != PAPER_MODEL:
        return "the transcription models the paper's energy only"
    robot = problem.robot
    if any(robot.drives[n].inductance > 0 for n in robot.joint_names):
        return "the transcription has no inductance term"
    if robot.acceleration_limit is not None:
        return "the transcription has no acceleration limits"
    try:
        load_casadi()
    except SolverUnavailableError as err:
        return f"CasADi with IPOPT is not available ({err})"
    return None


@dataclass(frozen=True)
class Transcribed:
    """The transcription's optimum as added knot velocities, and what IPOPT said.

    Attributes:
        W: Added knot velocities [rad/s], shape ``(len(joints), len(knots))``,
            or ``None`` where IPOPT's point is not usable (see :data:`USABLE`).
        note: IPOPT's status and iterations (or why the transcription failed).
        status: IPOPT's return status (``""`` where it raised).
        iterations: IPOPT's iterations, all solves of the mesh.
        evaluations: IPOPT's objective evaluations, all solves of the mesh.
    """

    W: np.ndarray | None
    note: str
    status: str = ""
    iterations: int = 0
    evaluations: int = 0


def transcribe(
    problem: PTPProblem,
    joints: tuple[int, ...],
    mesh_knots: np.ndarray,
    knots: np.ndarray,
    guess: Trajectory,
    tol: float = START_TOL,
    speed_scale: float = 1.0,
    clearance: Any = None,
    limit_scale: float = LIMIT_SCALE,
    position_room: float = 0.0,
) -> Transcribed:
    """The direct transcription on ``mesh_knots``, solved by IPOPT, read at ``knots``.

    Args:
        problem: The PTP problem.
        joints: Joints that carry a law (the others keep the reference).
        mesh_knots: Interior nodes of the transcription's mesh in [s]; among
            ``knots`` (then the result is exactly a law on ``knots``).
        knots: The law's interior knots in [s].
        guess: IPOPT's starting motion.
        tol: IPOPT's tolerance.
        speed_scale: Factor on the speed limits of ``joints`` in the NLP.
        clearance: A :class:`ptpopt.transcription.Clearance` to keep at the mesh
            nodes where the unconstrained solution comes closer (``None``: none).
        limit_scale: Factor on the drive limits in the NLP.
        position_room: Room [rad or m] inside the position limits in the NLP
            (see :func:`ptpopt.transcription.solve_mesh`).
    """
    ca = load_casadi()
    T = problem.duration
    tn = np.concatenate([[0.0], np.asarray(mesh_knots, dtype=float), [T]])
    fixed = tuple(k for k in range(problem.robot.n_joints) if k not in joints)
    start = split_state(guess.at_time)
    try:
        sol = solve_mesh(
            ca, problem, tn, start, fixed, START_QUAD, tol, START_MAX_ITER, False, "exact",
            limit_scale, clearance=clearance, speed_scale=speed_scale,
            position_room=position_room, time_left=remaining,
        )  # fmt: skip
    except (RuntimeError, InvalidInputError) as err:
        return Transcribed(None, f"transcription failed ({err})")
    note = f"transcription: IPOPT {sol.status} in {sol.iterations} iterations"
    W = None
    if sol.status in USABLE and np.all(np.isfinite(sol.v)):
        v_knots = np.column_stack([np.interp(knots, sol.t, sol.v[:, k]) for k in joints])
        _, v_ref, _ = problem.reference.at_time(knots)
        W = (v_knots - v_ref[:, list(joints)]).T
    return Transcribed(W, note, sol.status, sol.iterations, sol.evaluations)


def transcription_start(
    problem: PTPProblem,
    joints: tuple[int, ...],
    mesh_knots: np.ndarray,
    knots: np.ndarray,
    guess: Trajectory,
) -> tuple[np.ndarray | None, str]:
    """Knot velocities of the transcription's optimum, and what IPOPT said.

    The arguments are :func:`transcribe`'s (``guess``: the double-trapezoid
    optimum), at its default tolerance and speed limits, without clearance.

    Returns:
        ``(W, note)``: added knot velocities in [rad/s], shape
        ``(len(joints), len(knots))``, or ``None`` where IPOPT's point is not
        usable; ``note`` is IPOPT's status and iterations.
    """
    out = transcribe(problem, joints, mesh_knots, knots, guess)
    return out.W, out.note.replace("transcription:", "transcription start:", 1)


def starts_on_knots(
    base: Candidate, problem: PTPProblem, joints: tuple[int, ...], tk: np.ndarray, o: Any
) -> tuple[np.ndarray, list[np.ndarray]]:
    """The planner's optimum on the knots (exact: its breakpoints are knots), and the starts."""
    _, v_base, _ = base.optimal.at_time(tk)
    _, v_ref, _ = problem.reference.at_time(tk)
    W_dt = (v_base - v_ref)[:, list(joints)].T  # (n_joints_with_law, K)
    starts = [np.zeros_like(W_dt)] if base.status == Status.REFERENCE_KEPT else [W_dt]
    if o.from_reference and base.status != Status.REFERENCE_KEPT:
        starts.append(np.zeros_like(W_dt))
    return W_dt, starts


FELL_BACK = "searched from the double-trapezoid optimum"


def transcription_starts(
    problem: PTPProblem,
    joints: tuple[int, ...],
    tk: np.ndarray,
    o: PiecewiseLinearOptions,
    base: Candidate,
    model: EnergyModel,
    starts: list[np.ndarray],
) -> tuple[list[np.ndarray], str]:
    """``starts`` with the transcription's optimum in place of the planner's, and a note.

    The note is empty where the start was not tried, ends with
    :data:`FELL_BACK` where IPOPT's point was not usable.
    """
    if o.transcription_start is False:
        return starts, ""
    why = unsupported(problem, model)
    if why is not None:
        if o.transcription_start:
            err = SolverUnavailableError if "CasADi" in why else InvalidInputError
            raise err(f"transcription_start=True, but {why}")
        return starts, ""
    mesh = knot_times(problem.duration, problem.accel_time, int(o.knots))
    W, note = transcription_start(problem, joints, mesh, tk, base.optimal)
    if W is None:
        return starts, f"{note}; {FELL_BACK}"
    return [W] + ([np.zeros_like(W)] if o.from_reference else []), note
