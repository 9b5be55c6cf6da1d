"""The clearance in the transcription: distances at mesh nodes as CasADi callbacks, which nodes."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..collision import distance_gradient
from ..problem import PTPProblem
from .dynamics import differentiable_callback
from .spline import Solution, spline_at

CLEARANCE_BAND = 0.02
"""Mesh nodes whose distance on the first solution is within this [m] of the clearance are
constrained."""


DIST_STEP = 1e-5
"""Central-difference step [rad] of the collision distance in ``q`` (forward differences
left IPOPT's dual infeasibility at 4e-8, above its tolerance). Measured on a UR5 move
(ur5 23 of ``dev/bench/bench_arms.py``): 227 iterations on the fine mesh with 1e-5, 500
(the limit) with 1e-6; the convex hulls' distance kinks where its closest features
change, so what a smaller step gains in accuracy it loses in IPOPT's path."""


DIST_HESS_STEP = 1e-4
"""Step [rad] of the second differences of the collision distance in ``q``."""


DIST_SCALE = 0.01
"""Scale [m] of the distance rows of the NLP."""


@dataclass(frozen=True)
class Clearance:
    """The clearance the bound's motion must keep, and the checker that measures it.

    The bound imposes it at mesh nodes only, as ``d(q_k) >= clearance``: every
    motion that keeps it at every instant keeps it there, so the bound stays a
    relaxation of the planner's problem (its motion may dip below between
    nodes, which :attr:`~ptpopt.bound.Bound.clearance_issue` then reports).

    Attributes:
        checker: A :class:`~ptpopt.collision.CollisionChecker`.
        clearance: Distance in [m] the motion must stay above (the planner's
            clearance or the checker's own margin, the larger).
    """

    checker: Any
    clearance: float

    def distances(self, q: np.ndarray) -> np.ndarray:
        """Smallest pair distance [m] at each row of ``q`` ``(K, n)``."""
        return np.asarray(self.checker.min_distance(q), dtype=float)

    def near(self, q: np.ndarray, shifts: np.ndarray) -> np.ndarray:
        """Smallest pair distance [m] at ``q_k + shifts_m``, ``(K, M)`` (``q`` ``(K, n)``)."""
        return np.asarray(
            self.checker.min_distance_near(q, q[:, None, :] + shifts[None]), dtype=float
        )

    def keeps(self, sol: Solution, per_interval: int = 8) -> bool:
        """Whether the solution keeps the clearance at ``per_interval`` samples per interval."""
        u = np.linspace(0.0, 1.0, per_interval + 1)[:-1]
        t = np.append((sol.t[:-1, None] + np.diff(sol.t)[:, None] * u[None]).ravel(), sol.t[-1])
        q, _, _ = spline_at(sol.t, sol.q, sol.v, sol.a, t)
        return bool(self.distances(q).min() >= self.clearance)

    def keeps_at_nodes(self, sol: Solution) -> bool:
        """Whether the solution keeps the clearance at its mesh nodes (to 1 um)."""
        return bool(self.distances(np.asarray(sol.q)).min() >= self.clearance - 1e-6)


def distance_callback(ca: Any, clear: Clearance, n: int, K: int, keep: list[Any]) -> Any:
    """CasADi callback ``q (n K) -> distances (K)``, its Jacobian by central differences.

    Each point's distance depends on that point's ``q`` only: the Jacobian is
    block diagonal, ``2 n`` distance evaluations per point.
    """
    rows = np.repeat(np.arange(K), n)
    cols = np.arange(n * K)
    jac_sp = ca.Sparsity.triplet(K, n * K, rows.tolist(), cols.tolist())
    x_sp = ca.Sparsity.dense(n * K, 1)

    def dist(x: np.ndarray) -> np.ndarray:
        return clear.distances(x.reshape(K, n))

    def jac(x: np.ndarray) -> np.ndarray:
        # (K, n) row-major: the triplet order
        return distance_gradient(clear.checker, x.reshape(K, n), DIST_STEP).ravel()

    return differentiable_callback(
        ca, "distance", x_sp, ca.Sparsity.dense(K, 1), jac_sp, dist, jac, keep
    )


def distance_hessian(clear: Clearance, q: np.ndarray, lam: np.ndarray) -> np.ndarray:
    """``lam_k d^2 d_k / dq_k^2`` per point, ``(K, n, n)``, by central differences.

    Args:
        clear: The clearance (its checker's distances).
        q: Points ``(K, n)``.
        lam: Weight of each point's distance ``(K,)``.
    """
    K, n = q.shape
    h = DIST_HESS_STEP
    eye = np.eye(n) * h
    shifts = [np.zeros(n)] + [s * eye[i] for i in range(n) for s in (1, -1)]
    pairs = [(i, j) for i in range(n) for j in range(i + 1, n)]
    shifts += [
        a * eye[i] + b * eye[j] for i, j in pairs for a, b in ((1, 1), (1, -1), (-1, 1), (-1, -1))
    ]
    S = np.asarray(shifts)  # (M, n)
    D = clear.near(q, S)  # (K, len(S))
    H = np.zeros((K, n, n))
    d0 = D[:, 0]
    for i in range(n):
        H[:, i, i] = (D[:, 1 + 2 * i] - 2 * d0 + D[:, 2 + 2 * i]) / h**2
    base = 1 + 2 * n
    for k, (i, j) in enumerate(pairs):
        pp, pm, mp, mm = (D[:, base + 4 * k + c] for c in range(4))
        H[:, i, j] = H[:, j, i] = (pp - pm - mp + mm) / (4 * h**2)
    return H * lam[:, None, None]


def clear_from_coarser(
    tn: np.ndarray, guess: Any, coarser: Solution, clearance: Clearance
) -> np.ndarray:
    """Nodes of ``tn`` where a finer mesh imposes the clearance from its first solve.

    Those within the coarser mesh's longest interval of a node it
    constrained, and those where ``guess`` is near contact. The guess alone was not
    enough: the Panda's move 8 of ``dev/quality/quality.py`` (variant b) ends its
    constrained 60-interval solve 3.8 cm clear of contact, so no node of the
    120-interval guess was near; its first solve then went back into contact
    and needed a second (243 iterations, 34 s) with the clearance at 37 nodes.
    """
    t_c = coarser.t[list(coarser.clear_nodes)]
    reach = float(np.diff(coarser.t).max())
    close = np.abs(tn[:, None] - t_c[None]).min(axis=1) <= reach * (1 + 1e-9)
    return np.union1d(np.flatnonzero(close), near_contact(guess[0](tn), clearance))


def satisfiable(
    problem: PTPProblem, clear: tuple[Clearance, np.ndarray], N: int
) -> tuple[Clearance, np.ndarray] | None:
    """``clear`` without the end nodes (fixed: start and goal) whose distance is below its floor.

    Their rows are constants; the reference keeps the planner's clearance
    there, but a floor with a margin (the fast search's,
    :func:`ptpopt.optimize.piecewise_linear.fast._clearance`) can be above it, and a
    violated constant row makes the NLP infeasible. ``None``: no row left.
    """
    spec, idx = clear
    ends = [k for k in (0, N) if k in set(int(i) for i in idx)]
    if not ends:
        return clear
    d = spec.distances(np.array([problem.q_start if k == 0 else problem.q_goal for k in ends]))
    keep = np.setdiff1d(idx, [k for k, dk in zip(ends, d, strict=True) if dk < spec.clearance])
    return (spec, keep) if keep.size else None


def near_contact(q: np.ndarray, clearance: Clearance) -> np.ndarray:
    """Mesh nodes (rows of ``q``) whose distance is within :data:`CLEARANCE_BAND` of the floor.

    Nodes only: constraining the quadrature points as well (three nearly
    dependent rows per interval) made IPOPT stop at the "acceptable" level
    after 444 iterations on a UR5 move that the nodes alone solve in 320.
    """
    d = clearance.distances(np.asarray(q, dtype=float))
    near = np.flatnonzero(d < clearance.clearance + CLEARANCE_BAND)
    return near if len(near) else np.array([int(np.argmin(d))])
