"""The bound's outcome (:class:`Bound`) and its entry point :func:`energy_bound`."""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..collision import DEFAULT_CLEARANCE, clearance_issue, collision_checker
from ..energy import PAPER_MODEL, EnergyModel
from ..exceptions import InvalidInputError
from ..laws.motion_law import sample_times
from ..model.robot import Robot
from ..problem import PTPProblem, as_problem
from ..transcription.clearance import Clearance
from ..transcription.nlp import load_casadi, solve_mesh, split_state
from ..transcription.spline import Solution, spline_at
from .check import fine_grid_energy, mesh_nodes

DEFAULT_NODES = 120
"""Intervals of the finest mesh used by :func:`energy_bound`."""

MESH_INTERVALS = DEFAULT_NODES
"""The same number under a name that says what it counts (mesh intervals)."""

HESSIANS = {
    "exact": "the Lagrangian's Hessian, the RNEA's from its exact gradient (Dynamics.hessian)",
    "limited-memory": "IPOPT's L-BFGS approximation (slower, rarely reaches Solve_Succeeded)",
}
"""The Hessians IPOPT can use."""

VARIANTS = {
    "a": "bottleneck joint(s) keep the reference trapezoid; the others are free",
    "b": "every joint is free",
}
"""Registry of the bound variants."""


@dataclass(frozen=True)
class MeshLevel:
    """The bound on one mesh.

    Attributes:
        intervals: Mesh intervals over ``[0, T]``.
        energy: Fine-grid energy of that mesh's optimal motion in [J].
        energy_nlp: The NLP objective in [J].
        status: IPOPT's return status.
        iterations: IPOPT iterations.
        wall_time: Time spent on this mesh in [s].
    """

    intervals: int
    energy: float
    energy_nlp: float
    status: str
    iterations: int
    wall_time: float


@dataclass(frozen=True)
class Bound:
    """Outcome of :func:`energy_bound`.

    Attributes:
        energy: Energy of the optimal motion on the finest mesh in [J],
            recomputed on a grid of :data:`CHECK_SAMPLES` samples.
        energy_nlp: The NLP objective on the finest mesh in [J].
        tolerance: ``|energy - energy_nlp|`` in [J]: the certified
            quadrature tolerance of the number.
        mesh_change: Change of :attr:`energy` from the previous (coarser)
            mesh to the finest, in [J] (``nan`` with one mesh).
        joint_energy: Energy per joint in [J] (fine grid), read-only.
        joint_names: Joint names.
        variant: ``"a"`` or ``"b"`` (see :data:`VARIANTS`).
        success: IPOPT converged on the finest mesh (``Solve_Succeeded``:
            its tolerance ``tol`` met; "acceptable level" does not count).
        status: IPOPT's return status on the finest mesh.
        message: Human-readable summary.
        duration: Cycle time ``T`` in [s].
        t: Mesh nodes in [s], shape ``(N + 1,)``.
        q: Joint positions at the nodes in [rad], shape ``(N + 1, n_joints)``.
        v: Joint velocities at the nodes in [rad/s], same shape.
        a: Joint accelerations in [rad/s^2], constant on each interval
            ``[t[k], t[k+1])``, shape ``(N, n_joints)``.
        mesh: One :class:`MeshLevel` per mesh, coarse to fine.
        energy_ref: Energy of the reference motion in [J] (same fine grid).
        bottleneck: Indices of the bottleneck joints.
        wall_time: Total time in [s].
        min_distance: Smallest collision distance of the optimal motion in
            [m] (the robot's collision checker, self-collision; ``None`` when
            not checked). The transcription constrains it near contact, at
            the mesh nodes only (a relaxation: see ``collision``).
        clearance_points: Mesh nodes of the finest mesh where the collision
            distance was a constraint (0: the clearance did not bind, or no
            collision check).
        clearance_issue: ``""`` when the optimal motion keeps the planner's
            clearance at every instant (certified as the planner's own
            results are), else where it does not: the bound is then
            optimistic for this move's collision-free motions.
    """

    energy: float
    energy_nlp: float
    tolerance: float
    mesh_change: float
    joint_energy: np.ndarray
    joint_names: tuple[str, ...]
    variant: str
    success: bool
    status: str
    message: str
    duration: float
    t: np.ndarray = field(repr=False)
    q: np.ndarray = field(repr=False)
    v: np.ndarray = field(repr=False)
    a: np.ndarray = field(repr=False)
    mesh: tuple[MeshLevel, ...] = ()
    energy_ref: float = math.nan
    bottleneck: tuple[int, ...] = ()
    wall_time: float = 0.0
    min_distance: float | None = None
    clearance_issue: str = ""
    clearance_points: int = 0

    @property
    def breakpoints(self) -> np.ndarray:
        """The mesh nodes in [s]: where the piecewise-linear speeds kink."""
        return self.t

    def sample(self, dt: float = 1e-3) -> np.ndarray:
        """Sample times ``0, dt, ..., T`` in [s] (``T`` included), as a Trajectory's."""
        return sample_times(self.duration, dt)

    def at_time(self, t: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Positions, velocities and accelerations of the optimal motion.

        Args:
            t: Times in [s], any shape, clipped to ``[0, T]``.

        Returns:
            ``(q, v, a)``, each of shape ``t.shape + (n_joints,)``, in
            [rad], [rad/s], [rad/s^2].
        """
        return spline_at(self.t, self.q, self.v, self.a, t)


def _check_arguments(
    robot: Robot,
    variant: str,
    nodes: Any,
    levels: Any,
    quad: Any,
    energy_model: Any,
    hessian: Any = "exact",
) -> None:
    """Refuse bad options and what the transcription cannot honour."""
    if hessian not in HESSIANS:
        raise InvalidInputError(f"unknown hessian {hessian!r}; available: {', '.join(HESSIANS)}")
    if variant not in VARIANTS:
        raise InvalidInputError(f"unknown variant {variant!r}; available: {', '.join(VARIANTS)}")
    for name, val, low in (("nodes", nodes, 3), ("levels", levels, 1), ("quad", quad, 1)):
        if isinstance(val, bool) or not isinstance(val, (int, np.integer)) or val < low:
            raise InvalidInputError(f"{name} must be an integer >= {low}, got {val!r}")
    if nodes >> (levels - 1) < 3:
        raise InvalidInputError(f"nodes={nodes} is too few for {levels} mesh levels")
    if energy_model != PAPER_MODEL:
        raise InvalidInputError(
            "energy_bound supports the paper's energy model only (per-motor resistors, "
            f"eq. 10), got {energy_model!r}"
        )
    with_l = [n for n in robot.joint_names if robot.drives[n].inductance > 0]
    if with_l:
        raise InvalidInputError(
            "energy_bound neglects the armature inductance, but the drives of "
            f"{', '.join(with_l)} have La > 0; set their inductance to 0 for a bound"
        )


def _start_motion(start: Any, problem: PTPProblem) -> Any:
    """The motion behind ``start`` (``None``, a Trajectory or a Result), checked."""
    if start is None:
        return None
    motion = getattr(start, "optimal", start)
    if not callable(getattr(motion, "at_time", None)):
        raise InvalidInputError(
            f"start must be a Trajectory or a Result, got {type(start).__name__}"
        )
    T = problem.duration
    q, _, _ = motion.at_time(np.array([0.0, T]))
    if np.shape(q) != (2, problem.robot.n_joints):
        raise InvalidInputError(
            f"start has {np.shape(q)[-1]} joints, the robot {problem.robot.n_joints}"
        )
    duration = getattr(motion, "duration", T)
    if not (
        math.isclose(duration, T, rel_tol=1e-9)
        and np.allclose(q[0], problem.q_start, atol=1e-9)
        and np.allclose(q[1], problem.q_goal, atol=1e-9)
    ):
        raise InvalidInputError(
            "start is not a motion of this move (its duration, start or goal differ)"
        )
    return motion


def _solve_levels(
    ca: Any,
    problem: PTPProblem,
    fixed: tuple[int, ...],
    nodes: int,
    levels: int,
    quad: int,
    tol: float,
    max_iter: int,
    callback: Callable[[MeshLevel], Any] | None = None,
    start: Any = None,
    hessian: str = "exact",
    clearance: Clearance | None = None,
) -> tuple[list[MeshLevel], Solution, np.ndarray]:
    """Solve coarse to fine, each mesh from the previous solution (the first from ``start``)."""
    robot, T, Ta = problem.robot, problem.duration, problem.accel_time
    first = problem.reference if start is None else start
    guess: Any = split_state(first.at_time)
    mesh: list[MeshLevel] = []
    sol: Solution | None = None
    per_joint = np.zeros(robot.n_joints)
    for lev in range(levels):
        t_lev = time.perf_counter()
        n_lev = max(3, nodes >> (levels - 1 - lev))
        tn = mesh_nodes(T, Ta, n_lev)
        sol = solve_mesh(
            ca, problem, tn, guess, fixed, quad, tol, max_iter, warm=lev > 0, hessian=hessian,
            clearance=clearance, coarser=sol,
        )  # fmt: skip
        s = sol

        def state(t: np.ndarray, s: Solution = s) -> tuple[np.ndarray, ...]:
            return spline_at(s.t, s.q, s.v, s.a, t)

        per_joint = fine_grid_energy(robot, state, T, breakpoints=tn)
        mesh.append(
            MeshLevel(
                n_lev,
                float(per_joint.sum()),
                sol.energy_nlp,
                sol.status,
                sol.iterations,
                time.perf_counter() - t_lev,
            )
        )
        if callback is not None:
            callback(mesh[-1])
        guess = split_state(state)
    if sol is None:  # pragma: no cover - levels >= 1 is checked
        raise InvalidInputError("levels must be >= 1")
    return mesh, sol, per_joint


def energy_bound(
    robot: Robot | PTPProblem,
    q_start: Any = None,
    q_goal: Any = None,
    *,
    variant: str = "a",
    accel_fraction: float | None = None,
    accel_time: float | None = None,
    nodes: int = DEFAULT_NODES,
    levels: int = 2,
    quad: int = 2,
    tol: float = 1e-8,
    max_iter: int = 500,
    energy_model: EnergyModel = PAPER_MODEL,
    callback: Callable[[MeshLevel], Any] | None = None,
    start: Any = None,
    collision: Any = True,
    min_clearance: float | None = None,
    hessian: str = "exact",
) -> Bound:
    """The least energy of any smooth motion with the planner's constraints.

    Args:
        robot: The robot (:func:`ptpopt.load_robot`), or alone the problem that
            :func:`ptpopt.optimize` takes (:func:`ptpopt.build_problem`).
        q_start: Start configuration in [rad], shape ``(n_joints,)``.
        q_goal: Goal configuration in [rad], shape ``(n_joints,)``.
        variant: ``"a"`` (bottleneck joints keep the reference trapezoid) or
            ``"b"`` (every joint free); see :data:`VARIANTS`.
        accel_fraction: ``Ta / T`` of the reference trapezoids; default 1/3
            (as :func:`ptpopt.optimize`). It sets ``T`` and, in variant
            ``"a"``, the bottleneck's law.
        accel_time: ``Ta`` in [s] instead of ``accel_fraction``.
        nodes: Intervals of the finest mesh over ``[0, T]`` (mesh intervals,
            not the Gauss-Legendre points per piece that ``nodes`` means
            in :func:`ptpopt.energy` and :func:`ptpopt.optimize`).
        levels: Meshes solved, each twice as fine as the one before, the
            last with ``nodes`` intervals (``levels >= 2`` gives the mesh
            convergence in :attr:`Bound.mesh_change`).
        quad: Gauss-Legendre points per interval for the energy integral.
        tol: IPOPT's relative convergence tolerance.
        max_iter: IPOPT's iteration limit per mesh.
        energy_model: Only the paper's model (per-motor resistors, eq. 10)
            is supported; any other is refused.
        callback: Called with each :class:`MeshLevel` once solved (e.g. for progress).
        start: Initial guess of the coarsest mesh: a motion of the same move
            (a :class:`~ptpopt.laws.Trajectory`, or a :class:`~ptpopt.Result`,
            whose ``optimal`` motion is taken), e.g. ptpopt's own optimum;
            default the reference. Only IPOPT's starting point changes: the
            problem is the same (in variant ``"a"`` the bottleneck joints keep
            the reference law whatever ``start`` does).
        collision: Keep the planner's clearance (``True``: the robot's
            self-collision checker, as :func:`ptpopt.optimize`; a
            :class:`~ptpopt.collision.CollisionChecker`; ``False``: no
            collision constraint and no check). Where a mesh's solution comes
            closer than ``min_clearance``, that mesh is solved again with the
            distance constrained at the mesh nodes near contact (see
            :func:`~ptpopt.transcription.nlp.solve_mesh`): a relaxation of keeping it
            at every instant, so still a bound. The final motion is then
            checked at every instant as the planner's results are, and
            :attr:`Bound.clearance_issue` says whether it keeps the clearance
            between the nodes too.
            A move whose reference already comes closer (which the planner
            refuses) gets no constraint, only that check.
        min_clearance: Clearance in [m] of that constraint; default the
            planner's (:data:`~ptpopt.collision.DEFAULT_CLEARANCE`).
        hessian: IPOPT's Hessian of the Lagrangian, one of :data:`HESSIANS`:
            ``"exact"`` (default) or ``"limited-memory"``.

    Returns:
        The :class:`Bound`. IPOPT failing to converge is reported in
        ``success`` and ``status``, not raised.

    Raises:
        SolverUnavailableError: CasADi (with IPOPT) is not installed.
        InvalidInputError: Bad shapes or options, NaN, zero-length move; a
            problem given with a configuration or keyword it fixes; a
            drive with an inductance ``La > 0`` or a non-paper
            ``energy_model`` (the transcription has no ``La di/dt`` term and
            no shared bus).
        JointLimitViolation: Start or goal outside the joint limits.
    """
    t_start = time.perf_counter()
    arm = robot.robot if isinstance(robot, PTPProblem) else robot  # options first, as before
    _check_arguments(arm, variant, nodes, levels, quad, energy_model, hessian)
    ca = load_casadi()
    problem = as_problem(
        robot, q_start, q_goal, accel_fraction=accel_fraction, accel_time=accel_time
    )
    fixed = problem.bottleneck if variant == "a" else ()
    start = _start_motion(start, problem)
    checker = collision_checker(problem.robot, collision, None)
    clearance = DEFAULT_CLEARANCE if min_clearance is None else min_clearance
    keep_clear, ref_issue = _clearance_constraint(problem, checker, clearance)
    solved = _solve_levels(
        ca, problem, fixed, nodes, levels, quad, tol, max_iter, callback, start, hessian,
        keep_clear,
    )  # fmt: skip
    bound = _bound(problem, variant, *solved, t_start)
    return _with_clearance(bound, checker, clearance, ref_issue)


def _clearance_constraint(
    problem: PTPProblem, checker: Any, clearance: float
) -> tuple[Clearance | None, str]:
    """The clearance to impose (``None``: none), and why not when the reference collides.

    A reference that already comes too close (the planner refuses it) gets no
    constraint. The clearance is the one the final check certifies: the
    planner's, or the checker's own margin if larger.
    """
    if checker is None or checker.n_pairs == 0:
        return None, ""
    ref_issue, _ = clearance_issue(checker, problem.reference, clearance)
    if ref_issue:
        return None, ref_issue
    return Clearance(checker, max(clearance, checker.margin)), ""


def _with_clearance(bound: Bound, checker: Any, clearance: float, ref_issue: str = "") -> Bound:
    """``bound`` with its motion's collision distance and clearance verdict."""
    if checker is None or checker.n_pairs == 0:
        return bound
    issue, dist = clearance_issue(checker, bound, clearance)
    message = bound.message
    if ref_issue:
        message += (
            f"; no clearance constraint: the reference itself comes closer than "
            f"{clearance:g} m ({ref_issue})"
        )
    if issue:
        message += (
            f"; its motion does not keep the planner's clearance {clearance:g} m ({issue}): "
            "optimistic for collision-free motions"
        )
    return dataclasses.replace(bound, min_distance=dist, clearance_issue=issue, message=message)


def _bound(
    problem: PTPProblem,
    variant: str,
    mesh: list[MeshLevel],
    sol: Solution,
    per_joint: np.ndarray,
    t_start: float,
) -> Bound:
    """The :class:`Bound` of the solved meshes (the reference's energy on the same fine grid)."""
    robot, T, ref = problem.robot, problem.duration, problem.reference

    def ref_state(t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return ref.at_time(t)

    e_ref = float(fine_grid_energy(robot, ref_state, T, breakpoints=ref.breakpoints).sum())
    finest = mesh[-1]
    change = finest.energy - mesh[-2].energy if len(mesh) > 1 else math.nan
    success = finest.status == "Solve_Succeeded"
    per_joint.setflags(write=False)
    for arr in (sol.t, sol.q, sol.v, sol.a):
        arr.setflags(write=False)
    msg = (
        f"variant {variant}: {finest.energy:.6g} J on {finest.intervals} intervals "
        f"(NLP {finest.energy_nlp:.6g} J; previous mesh {change:+.3g} J); IPOPT: {finest.status}"
    )
    if sol.constrained:
        msg += f"; the clearance was a constraint at {sol.constrained} mesh nodes"
    return Bound(
        energy=finest.energy,
        energy_nlp=finest.energy_nlp,
        tolerance=abs(finest.energy - finest.energy_nlp),
        mesh_change=change,
        joint_energy=per_joint,
        joint_names=robot.joint_names,
        variant=variant,
        success=success,
        status=finest.status,
        message=msg,
        duration=T,
        t=sol.t,
        q=sol.q,
        v=sol.v,
        a=sol.a,
        mesh=tuple(mesh),
        energy_ref=e_ref,
        bottleneck=problem.bottleneck,
        wall_time=time.perf_counter() - t_start,
        clearance_points=sol.constrained,
    )
