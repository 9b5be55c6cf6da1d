"""SLSQP over the knot velocities: one phase's searches, with the positions and clearance kept."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..._threads import single_threaded_blas
from ...collision import clearance_issue
from ...collision.clearance import SAMPLE_MARGIN
from ...energy import PAPER_MODEL, EnergyModel
from ...laws import Trajectory
from ...laws.piecewise_linear import zero_displacement_basis
from ...problem import PTPProblem
from ...problem.constraints import has_drive_limits
from ..budget import check
from ..double_trapezoid.search import SEARCH_NODES
from .clearance import KnotDistances
from .constraints import POSITION_ROUNDS, extreme_times, linear_constraints
from .knots import trajectory_from_knots
from .objective import KnotObjective

FD_STEP = 1e-7
"""Forward-difference step of the gradient, relative to each joint's speed limit."""


def solve_phase(
    problem: PTPProblem,
    joints: tuple[int, ...],
    knots: np.ndarray,
    starts: list[np.ndarray],
    maxiter: int,
    ftol: float,
    e_ref: float,
    nodes: int,
    model: EnergyModel = PAPER_MODEL,
    clear: tuple[Any, float] | None = None,
) -> tuple[list[np.ndarray], int, bool, list[str], int, list[str]]:
    """SLSQP over the knot velocities of ``joints`` from each start.

    Args:
        starts: Knot velocities [rad/s], each of shape ``(len(joints), K)``,
            with zero displacement.
        clear: ``(checker, clearance [m])`` where collisions are checked:
            a solution that comes closer is searched again with the clearance
            as a constraint (:class:`~.clearance.KnotDistances`).

    Returns:
        ``(found, iterations, converged, messages, energy_evaluations,
        notes)``: ``found`` the knot-velocity arrays the searches ended at
        (one or more per start), ``notes[i]`` what was imposed on
        ``found[i]`` (``""``: nothing beyond the speed and position limits).
    """
    robot, T = problem.robot, problem.duration
    N = zero_displacement_basis(T, knots)
    scale = robot.velocity_limit[list(joints)].astype(float)
    obj = KnotObjective(problem, joints, knots, penalty=has_drive_limits(robot), model=model)
    obj.e_ref = e_ref
    phase = _Phase(problem, joints, knots, N, scale, obj, e_ref, maxiter, ftol)
    G, h = linear_constraints(problem, joints, knots, N, scale, positions=False)
    found, nit, converged, why, notes = [], 0, True, [], []
    for W0 in starts:
        x0 = np.concatenate([N.T @ W0[f] / scale[f] for f in range(len(joints))])
        out, it, ok, msg = phase.solve_from(x0, G, h, clear)
        nit += it
        found += [phase.to_W(x) for x, _ in out]
        notes += [note for _, note in out]
        if not ok:
            converged = False
            why.append(msg)
    return found, nit, converged, why, obj.nfev, notes


@dataclass(frozen=True)
class _Phase:
    """One phase's search: its variables (``x = z / scale``, ``W_f = N z_f``) and SLSQP runs."""

    problem: PTPProblem
    joints: tuple[int, ...]
    knots: np.ndarray
    N: np.ndarray
    scale: np.ndarray
    obj: KnotObjective
    e_ref: float
    maxiter: int
    ftol: float

    def to_W(self, x: np.ndarray) -> np.ndarray:
        """Knot velocities ``(len(joints), K)`` [rad/s] of the flat variables ``x``."""
        return self._maps()[0](x[None])[0]

    def _maps(self) -> tuple[Any, Any]:
        N, scale, nf = self.N, self.scale, len(self.joints)

        def to_W(X: np.ndarray) -> np.ndarray:
            Z = X.reshape(X.shape[0], nf, N.shape[1]) * scale[:, None]
            return np.einsum("kz,bfz->bfk", N, Z)

        def to_W_adjoint(g: np.ndarray) -> np.ndarray:  # d/dW (nf, K) -> d/dX (nf, nz)
            return np.einsum("kz,fk->fz", N, g) * scale[:, None]

        return to_W, to_W_adjoint

    def search(
        self, x0: np.ndarray, G: np.ndarray, h: np.ndarray, extra: Any = None
    ) -> tuple[np.ndarray, int, bool, str]:
        """:func:`_search` from ``x0``."""
        return _search(self.obj, self._maps(), x0, G, h, self.e_ref, self.maxiter, self.ftol, extra)

    def trajectory(self, x: np.ndarray) -> Trajectory:
        return trajectory_from_knots(self.problem, self.joints, self.knots, self.to_W(x))

    def energy(self, x: np.ndarray) -> float:
        """The search's (penalised) energy [J] at ``x`` (NaN where ``x`` is not finite)."""
        if not np.all(np.isfinite(x)):
            return math.nan
        return float(self.obj(self._maps()[0](x[None]), SEARCH_NODES)[0])

    def solve_from(
        self, x0: np.ndarray, G: np.ndarray, h: np.ndarray, clear: tuple[Any, float] | None
    ) -> tuple[list[tuple[np.ndarray, str]], int, bool, str]:
        """The searches from ``x0``: ``([(x, note), ...], iterations, converged, message)``."""
        x, it, ok, msg = self.search(x0, G, h)
        again = self.keep_positions(x0, x, G, h)
        if again is not None:
            x, G, h, it2, ok, msg = again
            it += it2
        out = [(x, "")]
        if clear is not None and np.all(np.isfinite(x)):
            kept = self.keep_clearance(x0, x, G, h, *clear)
            if kept is not None:
                xs, it3, ok, msg, samples = kept
                it += it3
                note = f"the clearance was a constraint of the search at {samples} times"
                out += [(xc, note) for xc in xs]
        return out, it, ok, msg

    def keep_positions(
        self, x0: np.ndarray, x: np.ndarray, G: np.ndarray, h: np.ndarray, extra: Any = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, int, bool, str] | None:
        """Where a position limit binds: impose it and search again.

        On a time grid and where the last solution's positions peak
        (:func:`extreme_times`), up to :data:`POSITION_ROUNDS` times, from
        ``x0``, then from the last solution (``extra``: a further constraint,
        as for :func:`_search`). Returns ``(x, G, h, iterations, converged,
        message)``, ``None`` where nothing was imposed (``x`` keeps the
        limits, or is not finite).
        """
        p, times, ran = self.problem, np.empty(0), None
        for rounds in range(POSITION_ROUNDS):
            if not np.all(np.isfinite(x)):
                break
            traj = self.trajectory(x)
            if not p.violations(traj):
                break
            times = np.union1d(times, extreme_times(traj))
            G, h = linear_constraints(p, self.joints, self.knots, self.N, self.scale, True, times)
            x, it, ok, msg = self.search(x0 if rounds == 0 else x, G, h, extra)
            ran = (x, G, h, it + (ran[3] if ran else 0), ok, msg)
        return ran

    def usable(self, x: np.ndarray, checker: Any, clearance: float) -> bool:
        """Finite, below the reference's energy and keeping the clearance.

        SLSQP from a colliding solution can end far outside (ur5 moves 22 and
        48 of ``dev/bench/bench_arms.py``: search energies of 5e8 and 3e7 J).
        """
        if not self.energy(x) < self.e_ref:  # NaN: not finite
            return False
        return not clearance_issue(checker, self.trajectory(x), clearance)[0]

    def keep_clearance(
        self, x0: np.ndarray, x: np.ndarray, G: np.ndarray, h: np.ndarray, checker: Any,
        clearance: float,
    ) -> tuple[list[np.ndarray], int, bool, str, int] | None:  # fmt: skip
        """Where the solution comes closer than the clearance: search again with it imposed.

        At the sample times within :data:`~ptpopt.collision.clearance.BAND` of the floor on
        the solution or its start, from the solution, then the position
        limits again (:meth:`keep_positions`); where that end point is not
        usable (:meth:`usable`), also from the reference. Every finite end
        point is a candidate (the caller validates them, lowest first).
        Measured on ``dev/bench/bench_arms.py``'s four ur5 moves whose
        piecewise-linear optimum collides (22, 23, 44, 48): 32.3, 22.6, 29.2
        and 47.4 % saved, against 23.3, 10.5, 20.7 and 35.3 % from the
        scale-back alone (about the double trapezoid's).

        Returns:
            ``(end points, iterations, converged, message, sample times)``;
            ``None`` where ``x`` keeps the clearance or no sample is near.
        """
        issue, _ = clearance_issue(checker, self.trajectory(x), clearance)
        if not issue:
            return None
        floor = max(clearance, checker.margin) + SAMPLE_MARGIN
        dist = KnotDistances(
            self.problem, self.joints, self.knots, self.N, self.scale, checker, floor
        )
        if dist.restrict([x, x0]) == 0:
            return None
        ends, nit, ok, msg = [], 0, True, ""
        for start in (x, np.zeros_like(x)):  # the reference keeps the clearance
            x1, it, ok, msg = self.search(start, G, h, extra=dist)
            again = self.keep_positions(x1, x1, G, h, extra=dist)
            if again is not None:
                x1, _, _, it2, ok, msg = again
                it += it2
            nit += it
            if np.all(np.isfinite(x1)):
                ends.append(x1)
            if self.usable(x1, checker, clearance):
                break
        return ends, nit, ok, msg, len(dist.t)


def _search(
    obj: KnotObjective,
    maps: tuple[Any, Any],
    x0: np.ndarray,
    G: np.ndarray,
    h: np.ndarray,
    e_ref: float,
    maxiter: int,
    ftol: float,
    extra: Any = None,
) -> tuple[np.ndarray, int, bool, str]:
    """SLSQP from ``x0`` on ``E / e_ref`` subject to ``G x <= h`` (and ``extra(x) >= 0``).

    ``maps`` is ``(to_W, its adjoint)``: search variables to knot
    velocities, and gradients back. Gradients are exact
    (:meth:`KnotObjective.gradient`: one motion and the torque's Jacobian),
    or, where that does not apply, forward differences with all ``n + 1``
    points in one batched energy call.
    Whitening the variables by the Hessian was tried and measured worse: on
    these motions the energy is close to piecewise linear (mechanical work
    dominates copper loss) and its Hessian indefinite.

    Returns:
        ``(x, iterations, converged, message)``.
    """
    n = x0.size
    slack = h - G @ x0
    to_W, to_W_adjoint = maps

    def fun(y: np.ndarray) -> float:
        check()
        return float(obj(to_W((x0 + y)[None]), SEARCH_NODES)[0] / e_ref)

    def grad(y: np.ndarray) -> np.ndarray:
        check()
        x = x0 + y
        g = obj.gradient(to_W(x[None])[0], SEARCH_NODES)
        if g is not None:  # chain rule through to_W (linear): W = N Z, Z = X scale
            return (to_W_adjoint(g) / e_ref).ravel()
        Y = np.repeat(y[None], n + 1, axis=0)
        Y[np.arange(1, n + 1), np.arange(n)] += FD_STEP
        E = obj(to_W(x0 + Y), SEARCH_NODES) / e_ref
        return (E[1:] - E[0]) / FD_STEP

    from scipy.optimize import minimize  # imported here: scipy.optimize is slow to import

    cons = [{"type": "ineq", "fun": lambda y: slack - G @ y, "jac": lambda y: -G}]
    if extra is not None:  # e.g. the clearance (.clearance.KnotDistances): its own Jacobian
        cons.append({"type": "ineq", "fun": lambda y: extra(x0 + y)})
        cons[-1]["jac"] = lambda y: extra.jacobian(x0 + y)
    with single_threaded_blas():
        sol = minimize(
            fun,
            np.zeros(n),
            jac=grad,
            method="SLSQP",
            constraints=cons,
            options={"maxiter": int(maxiter), "ftol": float(ftol)},
        )
    return x0 + sol.x, int(sol.nit), bool(sol.success), str(sol.message)
