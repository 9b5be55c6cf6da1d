r"""The energy-saving optimiser (paper Sect. 3.1, generalised to N joints).

Onto every free (non-bottleneck) joint ``k`` a double trapezoid with
parameters ``(alpha_k, h1_k)`` is added; all free joints are optimised
together, since each joint's torque depends on the others' motion:

.. math::

    \min_{\alpha, h_1} E(\alpha, h_1) \quad \text{s.t.} \quad
    \max_t |\dot q_k(t)| \le \dot q_{lim,k},\;
    q_{min,k} \le q_k(t) \le q_{max,k} \quad \forall k, t.

Each joint's parameters live in a box: ``a = alpha/T`` in
:data:`~ptpopt.problem.ALPHA_RANGE` and ``u`` in ``[-1, 1]``, with
``h1 = u * ub(alpha)`` for ``u >= 0`` and ``h1 = -u * lb(alpha)`` for
``u < 0``, where ``[lb, ub]`` is the exact feasible interval of ``h1``
(:meth:`PTPProblem.h1_bounds`). Every point of the box is feasible and
``u = 0`` is the reference.

Search: a vectorised coarse grid over each joint's box with the other joints
fixed, swept over the joints (cost linear in N, not exponential), then a
local polish from the best few grid minima: with one free joint a batched
block-Newton search (finite-difference gradient and Hessian from a stencil,
every start in the same few calls), with several a joint L-BFGS-B polish of
all ``2(N-1)`` parameters with batched finite-difference gradients. A
stencil check then confirms a local minimum (the energy has kinks where the
binding speed constraint changes, and the optimum often sits on one). No
random numbers are used: the result is deterministic.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from .energy import (
    DEFAULT_NODES,
    PAPER_MODEL,
    DriveArrays,
    EnergyModel,
    energy,
    piecewise_energy,
    subdivision,
)
from .exceptions import InvalidInputError
from .motion_laws import SumLaw
from .motion_laws.double_trapezoid import double_trapezoid_breakpoints
from .motion_laws.lobe import lobe
from .problem import ALPHA_RANGE, PTPProblem, build_problem
from .result import JointParameters, Result
from .robot import Robot

SEARCH_NODES = 4
"""Gauss-Legendre nodes per piece during the coarse search (1e-6 relative)."""

DROP_RTOL = 1e-3
"""After 3 iterations, a polish start this much (relative) above the best is dropped."""

PENALTY = 10.0
"""Weight of drive-limit excess in the search, per unit of relative excess, x E_ref."""

KINK_ITER = 12
"""Block-Newton iterations allowed after L-BFGS-B stops at a kink (several joints)."""

STATIONARY_RTOL = 1e-8
"""A local minimum is accepted when no nearby stencil point is lower by this (relative)."""

LAWS = {
    "double-trapezoid": "the paper's double trapezoidal law (Fig. 3), 2 parameters per joint",
    "piecewise-linear": "velocity piecewise linear between knots, zero displacement, "
    "optimised by SLSQP from the double-trapezoid optimum (ptpopt.richer)",
}
"""Registry of zero-displacement law families."""


def available_laws() -> dict[str, str]:
    """Names of the zero-displacement law families and what they are."""
    return dict(LAWS)


class BatchObjective:
    """Energy of many candidate parameter sets at once.

    Args:
        problem: The PTP problem.

    Call with ``X`` of shape ``(K, n_free, 2)`` in box coordinates
    ``(a, u)``; returns ``(K,)`` energies in [J].
    """

    def __init__(
        self, problem: PTPProblem, penalty: bool = False, model: EnergyModel = PAPER_MODEL
    ) -> None:
        self.problem = problem
        self.penalty = penalty
        self.model = model
        self.drives = DriveArrays.of(problem.robot)
        self.nfev = 0
        ref = problem.reference
        self.q0 = np.array([law.start for law in ref.laws])  # type: ignore[attr-defined]
        self.vpk = np.array([law.peak_velocity for law in ref.laws])  # type: ignore[attr-defined]
        self.base_edges = np.sort(
            np.concatenate(
                [problem.base(0).breakpoints, subdivision(problem.robot, problem.duration)]
            )
        )
        self.e_ref = 1.0
        nj, free = problem.robot.n_joints, problem.free
        # added lobe -> joint incidence: first lobes, then second lobes
        self.mix_added = np.concatenate([np.eye(nj)[list(free)]] * 2, axis=0).reshape(-1, nj)

    def parameters(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Map box coordinates to ``(alpha [s], h1 [rad/s])``, each ``(K, n_free)``."""
        p = self.problem
        alpha = X[..., 0] * p.duration
        # the bounds depend on alpha only: a coarse grid has few distinct rows
        rows, inverse = np.unique(alpha.reshape(-1, alpha.shape[-1]), axis=0, return_inverse=True)
        lb, ub = (b[inverse.ravel()].reshape(alpha.shape) for b in p.h1_bounds(p.free, rows))
        u = X[..., 1]
        return alpha, np.where(u >= 0, u * ub, -u * lb)

    def evaluate(
        self, X: np.ndarray, nodes: int = DEFAULT_NODES, peaks: bool = False
    ) -> dict[str, np.ndarray]:
        """Per-joint energy arrays (see :func:`ptpopt.energy.piecewise_energy`)."""
        p = self.problem
        X = np.asarray(X, dtype=float)
        K = X.shape[0]
        alpha, h1 = self.parameters(X)
        T, Ta, r = p.duration, p.accel_time, p.accel_ratio
        inner = double_trapezoid_breakpoints(T, alpha, r)[..., 1:-1].reshape(K, -1)
        edges = np.sort(
            np.concatenate(
                [np.broadcast_to(self.base_edges, (K, len(self.base_edges))), inner], axis=1
            ),
            axis=1,
        )
        # The reference lobes of all joints share their shape (start 0, length
        # T, ratio Ta/T): one unit lobe scaled by each joint's peak speed. The
        # two lobes of every free joint's added law go in one vectorised call.
        start = np.concatenate([np.zeros_like(alpha), alpha], axis=1)
        length = np.concatenate([alpha, T - alpha], axis=1)
        height = np.concatenate([h1, -h1 * alpha / (T - alpha)], axis=1)
        start, length, height = (x[:, None, :] for x in (start, length, height))
        mix, vpk, q0 = self.mix_added, self.vpk, self.q0

        def laws(t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
            d0, v0, a0 = lobe(t[..., None], 0.0, T, Ta / T, 1.0)
            d, v, a = lobe(t[..., None], start, length, r, height)
            return q0 + d0 * vpk + d @ mix, v0 * vpk + v @ mix, a0 * vpk + a @ mix

        # Accelerations are constant inside a piece: the laws are evaluated
        # once per piece (start position and speed, middle acceleration), and
        # every node of the piece follows from q0 + v0 s + a s^2 / 2.
        lo = edges[:, :-1]
        q_s, v_s, _ = laws(lo)
        _, _, a_m = laws(0.5 * (lo + edges[:, 1:]))
        q_s, v_s, a_m = q_s[:, :, None], v_s[:, :, None], a_m[:, :, None]

        def state(t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
            s = (t - lo[..., None])[..., None]  # time into the piece, (K, P, m, 1)
            v = v_s + a_m * s
            return q_s + (v_s + 0.5 * a_m * s) * s, v, np.broadcast_to(a_m, v.shape)

        self.nfev += K
        return piecewise_energy(
            p.robot, edges, state, nodes=nodes, peaks=peaks, drives=self.drives, model=self.model
        )

    def __call__(self, X: np.ndarray, nodes: int = DEFAULT_NODES) -> np.ndarray:
        """Total energy in [J] of each candidate, shape ``(K,)``.

        With drive limits, a candidate exceeding one pays a penalty of
        :data:`PENALTY` times the reference energy per unit of relative
        excess (continuous, so the polish can follow it back).
        """
        res = self.evaluate(X, nodes, peaks=self.penalty)
        if self.penalty:
            return penalised(self.problem.robot, res, res["drawn"], self.e_ref)
        return res["drawn"]


def penalised(robot: Robot, res: dict[str, np.ndarray], E: np.ndarray, e_ref: float) -> np.ndarray:
    """``E`` plus :data:`PENALTY` ``* e_ref`` per unit of relative drive-limit excess.

    Args:
        robot: The robot (its drives' ``peak_torque``, ``max_current``,
            ``bus_voltage``).
        res: Batched energy arrays with peaks (see
            :func:`ptpopt.energy.piecewise_energy`), ``(K, n_joints)`` each.
        E: Energies of the ``K`` candidates in [J].
        e_ref: Scale of the penalty in [J] (the reference energy).
    """
    excess = np.zeros_like(E)
    for peak, lim, _ in LIMIT_FIELDS:
        limit = np.array([getattr(robot.drives[n], lim) or np.inf for n in robot.joint_names])
        excess += np.maximum(res[peak] / (limit * (1 - 1e-9)) - 1.0, 0.0).sum(axis=1)
    return E + PENALTY * e_ref * excess


def optimize(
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
    min_clearance: float = 0.0,
    energy_model: EnergyModel = PAPER_MODEL,
    knots: int | None = None,
    reshape_bottleneck: bool = False,
) -> Result:
    """Find the minimum-energy motion with the reference's cycle time.

    Args:
        robot: The robot (see :func:`ptpopt.load_robot`).
        q_start: Start configuration in [rad], shape ``(n_joints,)``.
        q_goal: Goal configuration in [rad], shape ``(n_joints,)``.
        law: Zero-displacement law family (see :func:`available_laws`).
        accel_fraction: ``Ta / T`` of the reference trapezoids; default 1/3.
        accel_time: ``Ta`` in [s] instead of ``accel_fraction``.
        accel_ratio: ``t_alpha`` of the added lobes; default ``Ta / T``.
        optimize_stationary: Also add laws to joints that do not move.
        grid: Coarse grid per joint: points in ``alpha`` and in ``u``;
            default ``(24, 17)`` with one free joint, ``(12, 9)`` with more
            (each is searched in turn, so the cost grows linearly with N).
        sweeps: Passes of the per-joint coarse search over the joints.
        polish_starts: Grid minima the local polish starts from; default 3
            with one free joint, 1 with more.
        maxiter: Iteration limit of each local polish.
        nodes: Gauss-Legendre nodes per piece of the final energies.
        collision: Check the returned motion for self-collision (and
            obstacles) with :class:`ptpopt.collision.CollisionChecker`:
            ``True`` (default), ``False``, or a checker to use.
        obstacles: Static obstacles for the check: a TOML file or a sequence
            of :class:`ptpopt.collision.Obstacle`.
        min_clearance: Smallest distance in [m] the returned motion keeps.
        energy_model: How power becomes energy drawn (per-motor resistors as
            in the paper, a shared DC bus, storage, the gearbox direction);
            see :class:`ptpopt.energy.EnergyModel`.
        knots: ``law="piecewise-linear"`` only: uniform interior knots of the
            added laws (default :data:`ptpopt.richer.DEFAULT_KNOTS`).
        reshape_bottleneck: ``law="piecewise-linear"`` only: also reshape
            the bottleneck joint's acceleration and braking within its limit.

    Drive limits (``peak_torque``, ``max_current``, ``bus_voltage`` of the
    drives) are constraints: penalised in the search, checked exactly on the
    returned motion. A reference that already violates a drive limit or
    collides is returned with ``success=False``, ``status=3``. A candidate
    that fails a check has its added laws scaled towards zero until it
    passes, and the message says so.

    Returns:
        The :class:`Result`. Bad input raises; an optimiser that does not
        converge returns ``status=2`` with the best motion found.

    Raises:
        InvalidInputError: Bad shapes or options, NaN, zero-length move.
        JointLimitViolation: Start or goal outside the joint limits.
    """
    t_start = time.perf_counter()
    if law not in LAWS:
        raise InvalidInputError(f"unknown law {law!r}; available: {', '.join(LAWS)}")
    if law == "piecewise-linear":
        from .richer import DEFAULT_KNOTS, optimize_richer  # richer imports this module

        if energy_model != PAPER_MODEL:
            raise InvalidInputError("law='piecewise-linear' supports the paper's energy model only")
        return optimize_richer(
            robot,
            q_start,
            q_goal,
            knots=DEFAULT_KNOTS if knots is None else knots,
            reshape_bottleneck=reshape_bottleneck,
            accel_fraction=accel_fraction,
            accel_time=accel_time,
            accel_ratio=accel_ratio,
            optimize_stationary=optimize_stationary,
            grid=grid,
            sweeps=sweeps,
            polish_starts=polish_starts,
            maxiter=maxiter,
            nodes=nodes,
            collision=collision,
            obstacles=obstacles,
            min_clearance=min_clearance,
        )
    if knots is not None or reshape_bottleneck:
        raise InvalidInputError("knots and reshape_bottleneck need law='piecewise-linear'")
    problem = build_problem(
        robot,
        q_start,
        q_goal,
        accel_fraction=accel_fraction,
        accel_time=accel_time,
        accel_ratio=accel_ratio,
        optimize_stationary=optimize_stationary,
    )
    if isinstance(nodes, bool) or not isinstance(nodes, (int, np.integer)) or nodes < 2:
        raise InvalidInputError(f"nodes must be an integer >= 2, got {nodes!r}")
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
        grid = (24, 17) if single else (12, 9)
    if polish_starts is None:
        polish_starts = 3 if single else 1
    try:
        na, nu = (int(g) for g in grid)
    except (TypeError, ValueError):
        raise InvalidInputError(f"grid must be two integers (alpha, u), got {grid!r}") from None
    if na < 2 or nu < 3:
        raise InvalidInputError(f"grid must be at least (2, 3), got {grid}")
    options = {
        "law": law,
        "accel_fraction": problem.accel_time / problem.duration,
        "accel_time": problem.accel_time,
        "accel_ratio": problem.accel_ratio,
        "optimize_stationary": optimize_stationary,
        "grid": [na, nu],
        "sweeps": sweeps,
        "polish_starts": polish_starts,
        "maxiter": maxiter,
        "nodes": nodes,
        "gravity": robot.gravity.tolist(),
        "rotor_model": robot.rotor_model,
        "collision": collision is not False and collision is not None,
        "energy_model": dict(energy_model.__dict__)
        if isinstance(energy_model, EnergyModel)
        else str(energy_model),
        "min_clearance": min_clearance,
    }
    if not isinstance(energy_model, EnergyModel):
        raise InvalidInputError(f"energy_model must be an EnergyModel, got {energy_model!r}")
    ref_breakdown = energy(robot, problem.reference, nodes=nodes, model=energy_model)
    if not np.isfinite(ref_breakdown.total):
        raise InvalidInputError(
            "the reference motion's energy is not finite: its accelerations are too large "
            f"(Ta = {problem.accel_time:.3g} s); use a longer accel_time or accel_fraction"
        )
    checker = _collision_checker(robot, collision, obstacles)
    ctx = _Context(
        problem, ref_breakdown, options, t_start, checker, min_clearance, energy_model, nodes
    )
    bad_ref = _drive_violations(robot, ref_breakdown)
    if bad_ref:
        return ctx.reference(
            "the reference motion already violates a drive limit: " + "; ".join(bad_ref),
            success=False,
            status=3,
        )
    if checker is not None:
        check = checker.check_trajectory(problem.reference)
        ctx.distance_ref = check.min_distance
        if check.min_distance < min_clearance:
            pair = " and ".join(check.closest_pair)
            return ctx.reference(
                f"the reference motion collides or comes closer than {min_clearance:g} m "
                f"({pair}, {check.min_distance:.4g} m at t = {check.time_of_min:.4g} s)",
                success=False,
                status=3,
            )
    if not problem.free:
        why = (
            "every moving joint is at its speed limit (all are bottlenecks)"
            if len(problem.bottleneck) > 1
            else "no joint other than the bottleneck moves"
        )
        return ctx.reference(f"reference kept: {why}")
    obj = BatchObjective(problem, penalty=_has_drive_limits(robot), model=energy_model)
    obj.e_ref = ref_breakdown.total
    nf = len(problem.free)
    e_ref = ref_breakdown.total
    starts = _coarse_search(obj, nf, na, nu, sweeps, polish_starts)
    # local polish of all 2(N-1) parameters together, from the best grid minima:
    # with one free joint a batched block-Newton search (all starts in a few
    # calls), with more an L-BFGS-B polish; both end with a stencil check
    candidates = list(starts)
    converged, messages = True, []
    if nf == 1:
        x, n_it = _block_newton(obj, starts, nodes, max_iter=maxiter)
        ctx.nit += n_it
        candidates.extend(x)
        best = x[int(np.argmin(obj(x, nodes)))]
        better = _stencil_improvement(obj, best, nodes)
        if better is not None:
            x, n_it, converged, why = _polish(obj, better, nodes, e_ref, maxiter)
            ctx.nit += n_it
            candidates.append(x)
            if not converged:
                messages.append(why)
    else:
        for x0 in starts:
            x, n_it, ok, why = _polish(obj, x0, nodes, e_ref, maxiter)
            ctx.nit += n_it
            candidates.append(x)
            if not ok:
                converged = False
                messages.append(why)
    C = np.stack(candidates)
    order = np.argsort(obj(C, nodes))
    ctx.nfev = obj.nfev
    best = None
    notes: list[str] = []
    for rank, i in enumerate(order[: max(3, len(starts))]):
        alpha, h1 = (arr[0] for arr in obj.parameters(C[i][None]))
        found = ctx.validate(alpha, h1)
        if found is None:
            continue
        traj, bd, dist, note = found
        if note and rank == 0:
            notes.append(note)
        if best is None or bd.total < best[1].total:
            best = (traj, bd, dist, alpha, note)
        if not note:  # the lowest candidate that passes as it is: the others are higher
            break
    if best is None or best[1].total >= e_ref:
        why = "no added law lowers the energy of this move"
        if notes:
            why += " within the limits (" + "; ".join(notes) + ")"
        return ctx.reference(f"reference kept: {why}")
    traj, opt_breakdown, dist, alpha, note = best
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
                robot.joint_names[k],
                float(alpha[f]),
                float(h1[f]),
                float(h1[f] * alpha[f] / (problem.duration - alpha[f])),
                (float(lb), float(ub)),
            )
        )
    message = "optimised"
    if note:
        message += "; " + note
    if not converged:
        message += "; local polish stopped early: " + "; ".join(messages)
    return _result(
        problem,
        ref_breakdown,
        traj,
        opt_breakdown,
        success=True,
        status=0 if converged else 2,
        message=message,
        x=np.column_stack([alpha, h1]).ravel(),
        parameters=tuple(params),
        nit=ctx.nit,
        nfev=obj.nfev,
        options=options,
        t_start=t_start,
        distance_ref=ctx.distance_ref,
        distance_opt=dist,
    )


LIMIT_FIELDS = (
    ("peak_torque", "peak_torque", "N m"),
    ("peak_current", "max_current", "A"),
    ("peak_voltage", "bus_voltage", "V"),
)
"""(breakdown peak, drive limit, unit) of the limits beyond speed."""


def _has_drive_limits(robot: Robot) -> bool:
    return any(
        getattr(robot.drives[n], lim) is not None
        for n in robot.joint_names
        for _, lim, _ in LIMIT_FIELDS
    )


def _drive_violations(robot: Robot, breakdown: Any) -> list[str]:
    """Drive limits (motor torque, current, voltage) that a motion exceeds."""
    out = []
    for j in breakdown.joints:
        d = robot.drives[j.joint]
        for peak, lim, unit in LIMIT_FIELDS:
            limit = getattr(d, lim)
            if limit is not None and getattr(j, peak) > limit:
                out.append(
                    f"{j.joint}: {peak.replace('_', ' ')} {getattr(j, peak):.6g} {unit} "
                    f"> {lim.replace('_', ' ')} {limit:.6g} {unit}"
                )
    return out


def _collision_checker(robot: Robot, collision: Any, obstacles: Any) -> Any:
    if collision is False or collision is None:
        if obstacles is not None:
            raise InvalidInputError("obstacles given but collision checking is off")
        return None
    from .collision import CollisionChecker

    if isinstance(collision, CollisionChecker):
        if obstacles is not None:
            raise InvalidInputError("give obstacles to the CollisionChecker, not to optimize")
        return collision
    return CollisionChecker(robot, obstacles=obstacles)


class _Context:
    """What the validation of candidates and the early returns share."""

    def __init__(
        self,
        problem: PTPProblem,
        ref: Any,
        options: dict[str, Any],
        t0: float,
        checker: Any,
        clearance: float,
        model: EnergyModel = PAPER_MODEL,
        nodes: int = DEFAULT_NODES,
    ) -> None:
        self.problem, self.ref, self.options, self.t0 = problem, ref, options, t0
        self.model, self.nodes = model, nodes
        self.checker, self.clearance = checker, clearance
        self.distance_ref: float | None = None
        self.nit = 0
        self.nfev = 0

    def reference(self, message: str, success: bool = True, status: int = 1) -> Result:
        return _reference_result(
            self.problem,
            self.ref,
            message,
            self.options,
            self.nit,
            self.nfev,
            self.t0,
            success=success,
            status=status,
            distance=self.distance_ref,
        )

    def _problems(self, traj: Any) -> tuple[list[str], Any, float | None]:
        p = self.problem
        issues = p.violations(traj)
        bd = energy(p.robot, traj, model=self.model, nodes=self.nodes)
        issues += _drive_violations(p.robot, bd)
        dist = None
        if not issues and self.checker is not None:
            check = self.checker.check_trajectory(traj)
            dist = check.min_distance
            if dist < self.clearance:
                issues.append(
                    f"collision or clearance {dist:.4g} m < {self.clearance:g} m "
                    f"({' and '.join(check.closest_pair)} at t = {check.time_of_min:.4g} s)"
                )
        return issues, bd, dist

    def validate(self, alpha: np.ndarray, h1: np.ndarray) -> Any:
        """The candidate's trajectory if it passes every check, else a scaled-down one.

        Position limits are sampled in the search and drive limits penalised,
        and collisions are not searched at all, so a candidate may fail the
        exact checks; its added laws are then scaled towards zero (bisection
        on one common factor) to the largest factor that passes.

        Returns:
            ``(trajectory, breakdown, min_distance, note)`` or ``None``.
        """
        p = self.problem
        traj = p.trajectory(alpha, h1)
        issues, bd, dist = self._problems(traj)
        if not issues:
            return traj, bd, dist, ""
        good, bad, kept = 0.0, 1.0, None
        for _ in range(30):
            mid = 0.5 * (good + bad)
            t_mid = p.trajectory(alpha, h1 * mid)
            i_mid, b_mid, d_mid = self._problems(t_mid)
            if i_mid:
                bad = mid
            else:
                good, kept = mid, (t_mid, b_mid, d_mid)
        if kept is None:
            return None
        note = (
            f"the unconstrained optimum failed a check ({issues[0]}); "
            f"returned its added laws scaled by {good:.4g}, which pass every check"
        )
        return kept[0], kept[1], kept[2], note


def _coarse_search(
    obj: BatchObjective, nf: int, na: int, nu: int, sweeps: int, n_starts: int
) -> np.ndarray:
    """Per-joint coarse grids, others fixed, swept over the joints.

    Returns:
        Up to ``n_starts`` starting points ``(n, nf, 2)``: the best local
        minima of the last joint's grid in the last sweep.
    """
    a_grid = np.linspace(*ALPHA_RANGE, na)
    u_grid = np.linspace(-1.0, 1.0, nu if nu % 2 else nu + 1)  # odd: contains u = 0
    A, U = (g.ravel() for g in np.meshgrid(a_grid, u_grid, indexing="ij"))
    x = np.zeros((nf, 2))
    x[:, 0] = 0.5
    n_sweeps = max(1, sweeps) if nf > 1 else 1
    for _ in range(n_sweeps):
        for f in range(nf):
            X = np.repeat(x[None], len(A), axis=0)
            X[:, f, 0], X[:, f, 1] = A, U
            E = obj(X, SEARCH_NODES)
            x = X[int(np.argmin(E))].copy()
    # u = 0 is the reference for every alpha: a flat line of ties, not a start
    E = np.where(X[:, f, 1] == 0.0, np.inf, E) if np.isfinite(E).any() else E
    idx = _local_minima(E.reshape(na, -1), n_starts)
    return X[[i for i in idx if np.isfinite(E[i])] or [int(np.argmin(E))]]


def _joint_polish(
    obj: BatchObjective, x0: np.ndarray, nodes: int, scale: float, maxiter: int
) -> Any:
    """L-BFGS-B over all free joints' parameters, batched forward differences."""
    from scipy.optimize import minimize  # imported here: scipy.optimize is slow to import

    nf = x0.shape[0]
    lower = np.tile([ALPHA_RANGE[0], -1.0], nf)
    upper = np.tile([ALPHA_RANGE[1], 1.0], nf)
    step = 1e-7

    def fun_grad(z: np.ndarray) -> tuple[float, np.ndarray]:
        Z = np.repeat(z[None], 1 + z.size, axis=0)
        hs = np.where(z + step <= upper, step, -step)
        Z[np.arange(1, z.size + 1), np.arange(z.size)] += hs
        E = obj(Z.reshape(-1, nf, 2), nodes) / scale
        return float(E[0]), (E[1:] - E[0]) / hs

    sol = minimize(
        fun_grad,
        x0.ravel(),
        jac=True,
        method="L-BFGS-B",
        bounds=list(zip(lower, upper)),
        options={"maxiter": maxiter, "ftol": 1e-10, "gtol": 1e-8},
    )
    sol.x = np.clip(sol.x, lower, upper)
    return sol


_OFFSETS = np.array(
    [(1, 0), (-1, 0), (0, 1), (0, -1), (1, 1), (1, -1), (-1, 1), (-1, -1)], dtype=float
)
_LO = np.array([ALPHA_RANGE[0], -1.0])
_HI = np.array([ALPHA_RANGE[1], 1.0])


def _block_newton(
    obj: BatchObjective,
    starts: np.ndarray,
    nodes: int,
    max_iter: int = 60,
    h0: float = 1e-2,
    h_min: float = 1e-6,
) -> tuple[np.ndarray, int]:
    """Batched block-Newton descent with a stencil fallback, all starts at once.

    Each joint's ``(a, u)`` block gets a central-difference gradient and
    Hessian from an 8-point stencil (one batched call for every block of
    every start); then one batched call tries the Newton step of all blocks
    together, of each block alone, and along each coordinate alone, at three
    lengths. The best point evaluated (stencil points included) is kept, so
    the energy never increases; the stencil shrinks when nothing improves,
    which makes this a pattern search at kinks, where Newton steps fail.

    Returns:
        ``(x, iterations)`` with ``x`` of shape ``(S, nf, 2)``.
    """
    x = np.array(starts, dtype=float)
    S, nf, _ = x.shape
    fx = obj(x, nodes)
    h = np.full(S, h0)
    lengths = np.array([1.0, 0.5, 0.25])
    it = 0
    for it in range(1, max_iter + 1):
        live = h >= h_min
        if not np.any(live):
            break
        xs, hs = x[live], h[live]
        n = len(xs)
        c = np.clip(xs, _LO + hs[:, None, None], _HI - hs[:, None, None])
        P = np.repeat(np.repeat(c[:, None, None], nf, axis=1), 8, axis=2)  # (n, nf, 8, nf, 2)
        for f in range(nf):
            P[:, f, :, f, :] += _OFFSETS[None] * hs[:, None, None]
        E = obj(
            np.concatenate([c[:, None], P.reshape(n, nf * 8, nf, 2)], axis=1).reshape(-1, nf, 2),
            nodes,
        ).reshape(n, 1 + 8 * nf)
        fc, Es = E[:, :1], E[:, 1:].reshape(n, nf, 8)
        h2 = hs[:, None] ** 2
        ga = (Es[..., 0] - Es[..., 1]) / (2 * hs[:, None])
        gu = (Es[..., 2] - Es[..., 3]) / (2 * hs[:, None])
        haa = (Es[..., 0] - 2 * fc + Es[..., 1]) / h2
        huu = (Es[..., 2] - 2 * fc + Es[..., 3]) / h2
        hau = (Es[..., 4] - Es[..., 5] - Es[..., 6] + Es[..., 7]) / (4 * h2)
        det = haa * huu - hau**2
        pd = (haa > 0) & (det > 0)
        gnorm = np.sqrt(ga**2 + gu**2) + 1e-300
        fall = 4 * hs[:, None] / gnorm  # gradient step of length 4 h
        with np.errstate(divide="ignore", invalid="ignore"):
            da = np.where(pd, -(huu * ga - hau * gu) / det, -ga * fall)
            du = np.where(pd, -(haa * gu - hau * ga) / det, -gu * fall)
            da1 = np.where(haa > 0, -ga / haa, -np.sign(ga) * 4 * hs[:, None])
            du1 = np.where(huu > 0, -gu / huu, -np.sign(gu) * 4 * hs[:, None])
        full = np.stack([da, du], axis=-1)  # (n, nf, 2)
        only_a = np.stack([da1, 0 * da1], axis=-1)
        only_u = np.stack([0 * du1, du1], axis=-1)
        trials = [xs[:, None] + lengths[None, :, None, None] * full[:, None]]  # all blocks
        for f in range(nf):
            if nf == 1:  # the block's full step is the step of all blocks
                for step in (only_a, only_u):
                    trials.append(xs[:, None] + lengths[None, :, None, None] * step[:, None])
                break
            for step in (full, only_a, only_u):
                d = np.zeros_like(full)
                d[:, f] = step[:, f]
                trials.append(xs[:, None] + lengths[None, :, None, None] * d[:, None])
        T = np.clip(np.concatenate(trials, axis=1), _LO, _HI)  # (n, nt, nf, 2)
        Et = obj(T.reshape(-1, nf, 2), nodes).reshape(n, -1)
        allx = np.concatenate([c[:, None], P.reshape(n, nf * 8, nf, 2), T], axis=1)
        allE = np.concatenate([E, Et], axis=1)
        k = np.argmin(allE, axis=1)
        improved = allE[np.arange(n), k] < fx[live] * (1 - 1e-12)
        new_x = np.where(improved[:, None, None], allx[np.arange(n), k], xs)
        moved = np.abs(new_x - xs).max(axis=(1, 2))
        hs = np.where(improved, np.clip(moved, h_min / 2, h0), hs / 4)
        fx[live] = np.where(improved, allE[np.arange(n), k], fx[live])
        x[live], h[live] = new_x, hs
        if it >= 3:  # stop polishing starts that are clearly losing
            h[fx > fx.min() * (1 + DROP_RTOL)] = 0.0
    return x, it


def _polish(
    obj: BatchObjective,
    x0: np.ndarray,
    nodes: int,
    scale: float,
    maxiter: int,
) -> tuple[np.ndarray, int, bool, str]:
    """L-BFGS-B, then a stencil check; at a kink, block-Newton and a second check.

    The energy has kinks where the binding breakpoint of the speed limit
    changes (the optimum often sits on one), where L-BFGS-B stops with an
    abnormal line search. A point is accepted as a local minimum when no
    point of a small stencil around it (each parameter and each joint's
    ``(a, u)`` diagonals, at two step sizes) is lower by more than
    :data:`STATIONARY_RTOL` (relative); if one is, the batched block-Newton
    search (a pattern search at kinks) continues from it.

    Returns:
        ``(x, iterations, converged, message)``.
    """
    sol = _joint_polish(obj, x0, nodes, scale, maxiter)
    nit = int(sol.nit)
    x = sol.x.reshape(x0.shape)
    better = _stencil_improvement(obj, x, nodes)
    if better is None:
        return x, nit, True, ""
    xs, n_it = _block_newton(obj, better[None], nodes, max_iter=KINK_ITER, h0=1e-3)
    x = xs[0]
    nit += n_it
    if _stencil_improvement(obj, x, nodes) is None:
        return x, nit, True, ""
    return x, nit, False, f"no stationary point found (L-BFGS-B: {sol.message})"


def _stencil_improvement(obj: BatchObjective, x: np.ndarray, nodes: int) -> np.ndarray | None:
    """A stencil point lower than ``x``, or ``None`` if ``x`` is the lowest."""
    nf = x.shape[0]
    dirs = [(1, 0), (-1, 0), (0, 1), (0, -1), (1, 1), (1, -1), (-1, 1), (-1, -1)]
    pts = [x]
    for h in (1e-3, 1e-5):
        for f in range(nf):
            for da, du in dirs:
                y = x.copy()
                y[f] += (h * da, h * du)
                pts.append(y)
    P = np.stack(pts)
    P[..., 0] = np.clip(P[..., 0], *ALPHA_RANGE)
    P[..., 1] = np.clip(P[..., 1], -1.0, 1.0)
    E = obj(P, nodes)
    k = int(np.argmin(E))
    if E[k] < E[0] * (1 - STATIONARY_RTOL):
        return P[k]
    return None


def _local_minima(E: np.ndarray, k: int) -> list[int]:
    """Flat indices of up to ``k`` best local minima of a 2-D grid of values."""
    pad = np.pad(E, 1, constant_values=np.inf)
    core = pad[1:-1, 1:-1]
    is_min = np.ones_like(E, dtype=bool)
    for di in (-1, 0, 1):
        for dj in (-1, 0, 1):
            if di or dj:
                is_min &= (
                    core <= pad[1 + di : pad.shape[0] - 1 + di, 1 + dj : pad.shape[1] - 1 + dj]
                )
    idx = np.flatnonzero(is_min.ravel())
    idx = idx[np.argsort(E.ravel()[idx])]
    return [int(i) for i in idx[: max(1, k)]]


def _reference_result(
    problem: PTPProblem,
    breakdown: Any,
    message: str,
    options: dict[str, Any],
    nit: int,
    nfev: int,
    t_start: float,
    success: bool = True,
    status: int = 1,
    distance: float | None = None,
) -> Result:
    return _result(
        problem,
        breakdown,
        problem.reference,
        breakdown,
        success=success,
        status=status,
        message=message,
        x=np.zeros(0),
        parameters=(),
        nit=nit,
        nfev=nfev,
        options=options,
        t_start=t_start,
        distance_ref=distance,
        distance_opt=distance,
    )


def _result(
    problem: PTPProblem,
    ref: Any,
    optimal: Any,
    opt: Any,
    *,
    success: bool,
    status: int,
    message: str,
    x: np.ndarray,
    parameters: tuple[JointParameters, ...],
    nit: int,
    nfev: int,
    options: dict[str, Any],
    t_start: float,
    distance_ref: float | None,
    distance_opt: float | None,
) -> Result:
    """The :class:`Result` of ``problem`` with ``optimal`` (breakdowns ``ref``, ``opt``)."""
    return Result(
        success=success,
        status=status,
        message=message,
        x=x,
        fun=opt.total,
        nit=nit,
        nfev=nfev,
        duration=problem.duration,
        accel_time=problem.accel_time,
        joint_names=problem.robot.joint_names,
        bottleneck=problem.bottleneck_names,
        free=problem.free_names,
        reference=problem.reference,
        optimal=optimal,
        energy_ref=ref.total,
        energy_opt=opt.total,
        breakdown_ref=ref,
        breakdown_opt=opt,
        parameters=parameters,
        q_start=problem.q_start,
        q_goal=problem.q_goal,
        options=options,
        wall_time=time.perf_counter() - t_start,
        min_distance_ref=distance_ref,
        min_distance_opt=distance_opt,
    )
