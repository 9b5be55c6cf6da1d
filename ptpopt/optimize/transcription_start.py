"""A start for the piecewise-linear search: the direct transcription, solved by IPOPT.

The bound's transcription (:mod:`ptpopt.bound.nlp`) moves each joint with a
constant acceleration per mesh interval, i.e. a velocity linear between the
mesh nodes and zero at ``0`` and ``T``: on a mesh whose nodes are among the
law's knots, it is the piecewise-linear law's own family of motions. Solved
with its exact Hessian, IPOPT leaves the double trapezoid's basin where SLSQP
does not (the Panda's move 0 of ``scripts/quality.py``: 12.47 J from the
double-trapezoid optimum, 8.37 J from this start, bound 7.98 J), so SLSQP
then only polishes: its energy integral is ptpopt's own (adaptive, exact at
the kinks), the transcription's a two-point Gauss rule per interval.

The start is taken where the transcription models the energy exactly as the
search does: the paper's energy model and drives without inductance.
"""

from __future__ import annotations

import numpy as np

from ..energy import PAPER_MODEL, EnergyModel
from ..exceptions import InvalidInputError, SolverUnavailableError
from ..laws import Trajectory
from ..problem import PTPProblem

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
    try:
        from ..bound import load_casadi

        load_casadi()
    except SolverUnavailableError as err:
        return f"CasADi with IPOPT is not available ({err})"
    return None


def transcription_start(
    problem: PTPProblem,
    joints: tuple[int, ...],
    mesh_knots: np.ndarray,
    knots: np.ndarray,
    guess: Trajectory,
) -> tuple[np.ndarray | None, str]:
    """Knot velocities of the transcription's optimum, and what IPOPT said.

    Args:
        problem: The PTP problem.
        joints: Joints that carry a law (the others keep the reference).
        mesh_knots: Interior nodes of the transcription's mesh in [s]; among
            ``knots`` (then the start is exactly a law on ``knots``).
        knots: The law's interior knots in [s].
        guess: IPOPT's starting motion (the double-trapezoid optimum).

    Returns:
        ``(W, note)``: added knot velocities in [rad/s], shape
        ``(len(joints), len(knots))``, or ``None`` where IPOPT's point is not
        usable; ``note`` is IPOPT's status and iterations.
    """
    from ..bound import load_casadi
    from ..bound.nlp import solve_mesh, split_state

    ca = load_casadi()
    T = problem.duration
    tn = np.concatenate([[0.0], np.asarray(mesh_knots, dtype=float), [T]])
    fixed = tuple(k for k in range(problem.robot.n_joints) if k not in joints)
    start = split_state(guess.at_time)
    try:
        sol = solve_mesh(
            ca, problem, tn, start, fixed, START_QUAD, START_TOL, START_MAX_ITER, False, "exact",
            LIMIT_SCALE,
        )  # fmt: skip
    except (RuntimeError, InvalidInputError) as err:
        return None, f"transcription failed ({err})"
    note = f"transcription start: IPOPT {sol.status} in {sol.iterations} iterations"
    if sol.status not in USABLE or not np.all(np.isfinite(sol.v)):
        return None, note
    v_knots = np.column_stack([np.interp(knots, sol.t, sol.v[:, k]) for k in joints])
    _, v_ref, _ = problem.reference.at_time(knots)
    return (v_knots - v_ref[:, list(joints)]).T, note
