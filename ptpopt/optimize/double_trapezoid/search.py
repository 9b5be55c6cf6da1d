r"""The double-trapezoid search (paper Sect. 3.1, generalised to N joints).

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

from dataclasses import dataclass
from typing import Any

import numpy as np

from ... import _jit
from ..._threads import single_threaded_blas
from ...energy import (
    DEFAULT_NODES,
    PAPER_MODEL,
    DriveArrays,
    EnergyModel,
    fused,
    piecewise_energy,
    quadrature,
    subdivision,
)
from ...energy.integrate import piecewise_energy_at_nodes
from ...laws.double_trapezoid import inner_breakpoints
from ...model.robot import Robot
from ...problem import ALPHA_RANGE, PTPProblem
from ...problem.constraints import LIMIT_FIELDS, limit_values
from . import active_set
from .gradient import energy_gradient
from .states import candidate_nodes, state_function

SEARCH_NODES = 4
"""Gauss-Legendre nodes per piece in the local search (1e-6 relative)."""

COARSE_NODES = 2
"""Gauss-Legendre nodes per piece when ranking the coarse grid (the polish uses more)."""

FINE_U = 6
"""Geometric values ``u = ±2^-5, ±2^-7 ... ±2^-15`` added to the one-free-joint grid."""

DROP_RTOL = 1e-3
"""After 3 iterations, a polish start this much (relative) above the best is dropped."""

NODE_PEAK_MARGIN = 1e-3
"""The search reads peaks at the nodes and piece ends only (cheap) and penalises from this far
(relative) below each drive limit, so what lies between nodes stays inside; the returned
motion's peaks are checked exactly (refined) all the same."""

PENALTY = 10.0
"""Weight of drive-limit excess in the search, per unit of relative excess, x E_ref."""

KINK_ITER = 12
"""Block-Newton iterations allowed after L-BFGS-B stops at a kink (several joints)."""

KINK_ROUNDS = 30
"""Pattern steps along a kink after the block-Newton run, while the stencil still finds a
lower point (several free joints; a polish that ends at a stationary point never reaches
them): each goes to the lowest of the stencil's point and its step doubled up to 2^10
times (:func:`_along`)."""

VALLEY_ITER = 30
"""L-BFGS-B iterations in box coordinates before the cell descent (several free joints)."""

BOX_COMPILED = True
"""Whether :meth:`BatchObjective.parameters_and_bounds` takes
:meth:`~ptpopt.problem.reference.PTPProblem.box_parameters` where it applies
(the same numbers; ``dev/bench/value_path.py --path bounds`` turns it off to time both)."""

UNIQUE_MIN_ROWS = 32
"""Candidate batches up to this size get their speed bounds row by row (``np.unique`` costs
more than the duplicate rows of a gradient's batch); larger ones per distinct ``alpha``."""

STATIONARY_RTOL = 1e-8
"""A local minimum is accepted when no nearby stencil point is lower by this (relative)."""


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
        self.exact_gradient = False  # the polish's gradients: DoubleTrapezoidOptions.gradient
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
        self.free_index = np.array(free, dtype=np.int64)
        # the drive limits the penalty reads, once (each call rebuilt them from the drives)
        self.limits = tuple(limit_values(problem.robot, lim) for _, lim, _ in LIMIT_FIELDS)
        self._held: tuple[tuple[np.ndarray, ...], np.ndarray] | None = None  # see _held_limits

    def parameters(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Map box coordinates to ``(alpha [s], h1 [rad/s])``, each ``(K, n_free)``."""
        alpha, h1, _, _ = self.parameters_and_bounds(X)
        return alpha, h1

    def parameters_and_bounds(
        self, X: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`parameters` and the interval ``(lb, ub)`` of ``h1`` they scale ``u`` to."""
        p = self.problem
        if BOX_COMPILED:
            compiled = p.box_parameters(p.free, X)
            if compiled is not None:
                return compiled
        alpha = X[..., 0] * p.duration
        flat = alpha.reshape(-1, alpha.shape[-1])
        if len(flat) <= UNIQUE_MIN_ROWS:  # a gradient's few rows: computing them all is cheaper
            lb, ub = (b.reshape(alpha.shape) for b in p.h1_bounds(p.free, flat))
        else:  # the bounds depend on alpha only: a coarse grid has few distinct rows
            rows, inverse = np.unique(flat, axis=0, return_inverse=True)
            lb, ub = (b[inverse.ravel()].reshape(alpha.shape) for b in p.h1_bounds(p.free, rows))
        u = X[..., 1]
        return alpha, np.where(u >= 0, u * ub, -u * lb), lb, ub

    def evaluate(
        self, X: np.ndarray, nodes: int = DEFAULT_NODES, peaks: bool = False
    ) -> dict[str, np.ndarray]:
        """Per-joint energy arrays (see :func:`ptpopt.energy.piecewise_energy`)."""
        alpha, h1 = self.parameters(np.asarray(X, dtype=float))
        return self.evaluate_ah(alpha, h1, nodes, peaks)

    def evaluate_ah(
        self, alpha: np.ndarray, h1: np.ndarray, nodes: int = DEFAULT_NODES, peaks: bool = False
    ) -> dict[str, np.ndarray]:
        """Per-joint energy arrays for ``alpha`` [s] and ``h1`` [rad/s], each ``(K, n_free)``."""
        p = self.problem
        K = alpha.shape[0]
        T, Ta, r = p.duration, p.accel_time, p.accel_ratio
        if not self.drives.has_inductance and _jit.enabled(p.robot.n_joints):
            # pieces and node states in one compiled call, the same numbers as below (an
            # inductance's jumps at the piece ends need the state function)
            self.nfev += K
            _, half, q, v, a = candidate_nodes(
                alpha, h1, self.base_edges, quadrature(nodes).x, T, Ta / T, r,
                self.vpk, self.q0, self.free_index,
            )  # fmt: skip
            return piecewise_energy_at_nodes(
                p.robot, half, q, v, a, nodes, peaks, self.drives, self.model, compiled_rnea=True
            )
        inner = inner_breakpoints(T, alpha, r).reshape(K, -1)
        edges = np.sort(
            np.concatenate(
                [np.broadcast_to(self.base_edges, (K, len(self.base_edges))), inner], axis=1
            ),
            axis=1,
        )
        self.nfev += K
        state = state_function(
            edges, alpha, h1, T, Ta / T, r, self.vpk, self.q0, self.free_index, self.mix_added
        )
        return piecewise_energy(
            p.robot,
            edges,
            state,
            nodes=nodes,
            peaks=peaks,
            drives=self.drives,
            model=self.model,
            compiled_rnea=True,
        )

    def __call__(self, X: np.ndarray, nodes: int = DEFAULT_NODES) -> np.ndarray:
        """Total energy in [J] of each candidate, shape ``(K,)``.

        With drive limits, a candidate exceeding one pays a penalty of
        :data:`PENALTY` times the reference energy per unit of relative
        excess (continuous, so the polish can follow it back).
        """
        return self.energy_ah(*self.parameters(np.asarray(X, dtype=float)), nodes)

    def energy_ah(
        self, alpha: np.ndarray, h1: np.ndarray, nodes: int = DEFAULT_NODES
    ) -> np.ndarray:
        """Like calling the objective, for ``alpha`` [s] and ``h1`` [rad/s] of ``(K, n_free)``.

        Where the compiled loops run and :func:`ptpopt.energy.fused.drawn_applies`,
        the value comes from :func:`~ptpopt.energy.fused.drawn_energies`: the
        same numbers as :meth:`evaluate_ah` and :meth:`_value`, to the bit, at
        about two thirds of a one-candidate call's time (``dev/bench/evaluation_cost.py``).
        """
        if fused.drawn_applies(self.drives, self.model, self.problem.robot.n_joints):
            return self._drawn_energy(alpha, h1, nodes)
        return self._value(
            self.evaluate_ah(alpha, h1, nodes, peaks="nodes" if self.penalty else False)
        )

    def _drawn_energy(self, alpha: np.ndarray, h1: np.ndarray, nodes: int) -> np.ndarray:
        """:meth:`energy_ah` by the compiled value (states and torques as :meth:`evaluate_ah`'s)."""
        Q = quadrature(nodes)
        (_, half, _, v, _), tau = self._nodes_and_torques(alpha, h1, Q)
        return fused.drawn_energies(
            tau, v, half, Q, self.drives, self.model,
            self._held_limits() if self.penalty else None, PENALTY * self.e_ref,
        )  # fmt: skip

    def _nodes_and_torques(
        self, alpha: np.ndarray, h1: np.ndarray, Q: Any
    ) -> tuple[tuple[np.ndarray, ...], np.ndarray]:
        """:func:`~.states.candidate_nodes` and torques ``(K, P, m, nj)``."""
        p = self.problem
        T = p.duration
        self.nfev += alpha.shape[0]
        at = candidate_nodes(
            alpha, h1, self.base_edges, Q.x, T, p.accel_time / T, p.accel_ratio,
            self.vpk, self.q0, self.free_index,
        )  # fmt: skip
        _, _, q, v, a = at
        K, P, m, nj = q.shape
        S = K * P * m
        tau = p.robot.torques(q.reshape(S, nj), v.reshape(S, nj), a.reshape(S, nj))
        return at, tau.reshape(K, P, m, nj)

    def _held_limits(self) -> np.ndarray:
        """:attr:`limits` as :func:`penalised` divides by them, ``(3, nj)``, kept while they are."""
        if self._held is None or self._held[0] is not self.limits:
            held = np.stack([lim * (1 - NODE_PEAK_MARGIN) for lim in self.limits])
            self._held = (self.limits, held)
        return self._held[1]

    def _value(self, res: dict[str, np.ndarray]) -> np.ndarray:
        """The drawn energies of :meth:`evaluate_ah`'s result, penalised if asked."""
        if self.penalty:
            return penalised(
                self.problem.robot,
                res,
                res["drawn"],
                self.e_ref,
                margin=NODE_PEAK_MARGIN,
                limits=self.limits,
            )
        return res["drawn"]

    def value_and_gradient_ah(
        self, alpha: np.ndarray, h1: np.ndarray, nodes: int = DEFAULT_NODES
    ) -> tuple[float, tuple[np.ndarray, np.ndarray] | None]:
        """:meth:`energy_ah` of one candidate ``(1, n_free)``, and its exact gradient.

        The gradient is ``(dE/dalpha, dE/dh1)``
        (:func:`~.gradient.energy_gradient`), ``None`` where that does not
        apply or a drive-limit penalty is active (the caller then takes
        differences). The value is :meth:`energy_ah`'s, to the bit.

        Where :meth:`energy_ah` takes the compiled value, the gradient starts from
        that value's own nodes and torques (the same numbers it would compute again).
        """
        if fused.drawn_applies(self.drives, self.model, self.problem.robot.n_joints):
            Q = quadrature(nodes)
            at, tau = self._nodes_and_torques(alpha, h1, Q)
            half, v = at[1], at[3]
            drawn = fused.drawn_energies(tau, v, half, Q, self.drives, self.model)
            value = float(drawn[0])
            if self.penalty:
                limits = self._held_limits()
                value = float(
                    fused.drawn_energies(
                        tau, v, half, Q, self.drives, self.model, limits, PENALTY * self.e_ref
                    )[0]
                )
                if value > drawn[0]:
                    return value, None
            return value, energy_gradient(self, alpha, h1, nodes, at=(at, tau))
        res = self.evaluate_ah(alpha, h1, nodes, peaks="nodes" if self.penalty else False)
        value = float(self._value(res)[0])
        if value > res["drawn"][0]:
            return value, None
        return value, energy_gradient(self, alpha, h1, nodes)


def penalised(
    robot: Robot,
    res: dict[str, np.ndarray],
    E: np.ndarray,
    e_ref: float,
    margin: float = 1e-9,
    limits: tuple[np.ndarray, ...] | None = None,
) -> np.ndarray:
    """``E`` plus :data:`PENALTY` ``* e_ref`` per unit of relative drive-limit excess.

    Args:
        robot: The robot (its drives' ``peak_torque``, ``max_current``,
            ``bus_voltage``).
        res: Batched energy arrays with peaks (see
            :func:`ptpopt.energy.piecewise_energy`), ``(K, n_joints)`` each.
        E: Energies of the ``K`` candidates in [J].
        e_ref: Scale of the penalty in [J] (the reference energy).
        margin: Relative margin below each limit where the penalty starts.
        limits: ``limit_values(robot, lim)`` for each of :data:`LIMIT_FIELDS`
            (computed here when not given).
    """
    excess = np.zeros_like(E)
    if limits is None:
        limits = tuple(limit_values(robot, lim) for _, lim, _ in LIMIT_FIELDS)
    for (peak, _, _), limit in zip(LIMIT_FIELDS, limits):
        excess += np.maximum(res[peak] / (limit * (1 - margin)) - 1.0, 0.0).sum(axis=1)
    return E + PENALTY * e_ref * excess


def _coarse_search(
    obj: BatchObjective, nf: int, na: int, nu: int, sweeps: int, n_starts: int
) -> np.ndarray:
    """Per-joint coarse grids, others fixed, swept over the joints.

    With several free joints the grids are ranked on :data:`COARSE_NODES`
    nodes per piece (ranking only), and the starts are the distinct grid
    minima of the last sweep's joints (each a whole configuration).

    Returns:
        Up to ``n_starts`` starting points ``(n, nf, 2)``: with one free
        joint the best local minima of its grid.
    """
    a_grid = np.linspace(*ALPHA_RANGE, na)
    u_grid = np.linspace(-1.0, 1.0, nu if nu % 2 else nu + 1)  # odd: contains u = 0
    if nf == 1:
        # small added laws at every scale: a minimum at |u| = 1e-4 (a short
        # move of the free joint) is invisible to a uniform grid
        fine = 2.0 ** -np.arange(5, 5 + 2 * FINE_U, 2)
        u_grid = np.unique(np.concatenate([u_grid, fine, -fine]))
    A, U = (g.ravel() for g in np.meshgrid(a_grid, u_grid, indexing="ij"))
    x = np.zeros((nf, 2))
    x[:, 0] = 0.5
    n_sweeps = max(1, sweeps) if nf > 1 else 1
    nodes = COARSE_NODES
    pool: list[tuple[float, np.ndarray]] = []
    for sweep in range(n_sweeps):
        for f in range(nf):
            X = np.repeat(x[None], len(A), axis=0)
            X[:, f, 0], X[:, f, 1] = A, U
            E = obj(X, nodes)
            x = X[int(np.argmin(E))].copy()
            if sweep == n_sweeps - 1:
                pool.append((float(E.min()), x.copy()))
    if nf > 1:
        pool.sort(key=lambda item: item[0])
        distinct: list[np.ndarray] = []
        for _, y in pool:
            if all(np.abs(y - d).max() > 1e-12 for d in distinct):
                distinct.append(y)
        return np.stack(distinct[: max(1, n_starts)])
    # u = 0 is the reference for every alpha: a flat line of ties, not a start
    E = np.where(X[:, f, 1] == 0.0, np.inf, E) if np.isfinite(E).any() else E
    idx = _local_minima(E.reshape(na, -1), n_starts)
    return X[[i for i in idx if np.isfinite(E[i])] or [int(np.argmin(E))]]


def _joint_polish(
    obj: BatchObjective, x0: np.ndarray, nodes: int, scale: float, maxiter: int
) -> Any:
    """L-BFGS-B over all free joints' parameters (batched forward differences or exact)."""
    from scipy.optimize import minimize  # imported here: scipy.optimize is slow to import

    nf = x0.shape[0]
    lower = np.tile([ALPHA_RANGE[0], -1.0], nf)
    upper = np.tile([ALPHA_RANGE[1], 1.0], nf)
    step = 1e-7

    def fun_grad(z: np.ndarray) -> tuple[float, np.ndarray]:
        hs = np.where(z + step <= upper, step, -step)
        if obj.exact_gradient:
            exact = _box_gradient(obj, z.reshape(1, nf, 2), nodes, hs.reshape(nf, 2)[:, 0])
            if exact is not None:
                return exact[0] / scale, exact[1].ravel() / scale
        Z = np.repeat(z[None], 1 + z.size, axis=0)
        Z[np.arange(1, z.size + 1), np.arange(z.size)] += hs
        E = obj(Z.reshape(-1, nf, 2), nodes) / scale
        return float(E[0]), (E[1:] - E[0]) / hs

    with single_threaded_blas():  # also holds scipy's own OpenBLAS, loaded with minimize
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


def _box_gradient(
    obj: BatchObjective, X: np.ndarray, nodes: int, a_step: np.ndarray
) -> tuple[float, np.ndarray] | None:
    """The energy and its exact gradient in box coordinates ``(a, u)``, ``(nf, 2)``.

    ``alpha = a T``; ``h1 = u ub(alpha)`` for ``u >= 0``, ``-u lb(alpha)``
    below, so ``dE/du = dE/dh1 ub`` (or ``-lb``) and ``dE/da = T (dE/dalpha +
    dE/dh1 u ub'(alpha))``: the exact gradient of the energy
    (:meth:`BatchObjective.value_and_gradient_ah`) and the bounds' slope by
    a one-sided difference with the step ``a_step`` (of ``a``, signed) the
    differences take. ``None`` where the exact gradient does not apply.
    """
    p = obj.problem
    alpha, h1, lb, ub = obj.parameters_and_bounds(X)
    value, g = obj.value_and_gradient_ah(alpha, h1, nodes)
    if g is None:
        return None
    T, u = p.duration, X[0, :, 1]
    lb2, ub2 = p.h1_bounds(p.free, alpha + a_step * T)
    up = u >= 0
    width = np.where(up, ub[0], -lb[0])
    slope = np.where(up, ub2[0] - ub[0], -(lb2[0] - lb[0])) / (a_step * T)
    grad = np.stack([T * (g[0] + g[1] * u * slope), g[1] * width], axis=-1)
    return value, grad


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


def _along(obj: BatchObjective, x: np.ndarray, better: np.ndarray, nodes: int) -> np.ndarray:
    """The lowest of ``better + (2^k - 1) (better - x)``, ``k = 0 .. 10`` (one batch).

    ``better`` is the stencil's lower point next to ``x``, where the polish
    stopped: one joint's step along a kink the cells do not know. The
    doubled steps follow the valley it points along (``k = 0``: ``better``).
    """
    steps = (2.0 ** np.arange(11.0) - 1.0)[:, None, None]
    P = better[None] + steps * (better - x)[None]
    P[..., 0] = np.clip(P[..., 0], *ALPHA_RANGE)
    P[..., 1] = np.clip(P[..., 1], -1.0, 1.0)
    return P[int(np.argmin(obj(P, nodes)))]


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


def search_starts(
    obj: BatchObjective, nf: int, na: int, nu: int, sweeps: int, n_starts: int
) -> np.ndarray:
    """Starting points of the local polish: the coarse search's best minima.

    Args:
        obj: The batched objective.
        nf: Free joints.
        na: Grid points in ``a`` per joint.
        nu: Grid points in ``u`` per joint.
        sweeps: Passes of the per-joint search over the joints.
        n_starts: Starting points wanted.

    Returns:
        Up to ``n_starts`` points ``(n, nf, 2)`` in box coordinates.
    """
    return _coarse_search(obj, nf, na, nu, sweeps, n_starts)


@dataclass(frozen=True)
class Certificate:
    """First-order optimality evidence of a polished point.

    Attributes:
        stencil: No point of the stencil (each joint's ``(a, u)`` axes and
            diagonals at steps 1e-3 and 1e-5, in the box, so all feasible)
            is lower by :data:`STATIONARY_RTOL` relative.
        kkt_residual: Residual of the KKT conditions in ``(alpha / T,
            h1 / v_lim)``, in units of ``E_ref`` per unit of those (see
            :func:`ptpopt.optimize.double_trapezoid.active_set.kkt_residual`): 0 at a KKT
            point of the speed- and position-constrained problem.
        x: The certified point in box coordinates ``(nf, 2)``.
    """

    stencil: bool
    kkt_residual: float
    x: np.ndarray

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready form (without the point)."""
        return {
            "stencil": self.stencil,
            "stencil_rtol": STATIONARY_RTOL,
            "kkt_residual": self.kkt_residual,
        }


@dataclass(frozen=True)
class PolishEnd:
    """How one local polish ended.

    Attributes:
        converged: It passed the stencil check.
        messages: Why not, when not.
        certificate: The :class:`Certificate` of its point.
    """

    converged: bool
    messages: list[str]
    certificate: Certificate


def polish(
    obj: BatchObjective,
    starts: np.ndarray,
    nodes: int,
    e_ref: float,
    maxiter: int,
    first: int | None = None,
    kink_rounds: int = KINK_ROUNDS,
) -> tuple[list[np.ndarray], int, list[PolishEnd]]:
    """Local polish of all free joints' parameters together, from ``starts``.

    With one free joint a batched block-Newton search (all starts in a few
    calls). With several, the starts are screened by a short SQP each and
    the best is polished by the active-set method of
    :mod:`~ptpopt.optimize.double_trapezoid.active_set` (SQP in the smooth cells between the
    energy's kinks). With ``first``, only ``starts[:first]`` are screened
    and polished so; the best of the others (screened if several) is
    polished too. The caller ranks and checks every candidate, so this never
    ends higher than ``starts[:first]`` alone (to the energies' accuracy).
    Both end with the stencil check.

    Args:
        obj: The batched objective.
        starts: Starting points ``(n, nf, 2)`` (see :func:`search_starts`).
        nodes: Gauss-Legendre nodes per piece.
        e_ref: Scale of the energy in [J] (the reference's).
        maxiter: Iteration limit of each polish.
        first: With several free joints: the starts of the first polish
            (default all); the others make a second
            (``DoubleTrapezoidOptions(polish_starts >= 2)``).
        kink_rounds: With several free joints: :data:`KINK_ROUNDS`, or fewer
            (the frictionless start of a search with friction takes none: a
            start need not be stationary).

    Returns:
        ``(candidates, iterations, ends)``: the starts and every polished
        point, to be ranked by the caller, and how each polish ended (one
        :class:`PolishEnd`, two with a second polish; the first is the
        first polish's).
    """
    nf = starts.shape[1]
    candidates = list(starts)
    converged, messages, nit = True, [], 0
    if nf == 1:
        x, n_it = _block_newton(obj, starts, nodes, max_iter=maxiter)
        nit += n_it
        candidates.extend(x)
        best = x[int(np.argmin(obj(x, nodes)))]
        better = _stencil_improvement(obj, best, nodes)
        if better is not None:
            best, n_it, converged, why = _polish(obj, better, nodes, e_ref, maxiter)
            nit += n_it
            candidates.append(best)
            if not converged:
                messages.append(why)
        kkt = active_set.kkt_at(obj, best, nodes, e_ref)
        return candidates, nit, [PolishEnd(converged, messages, Certificate(converged, kkt, best))]
    head, rest = (starts, starts[:0]) if first is None else (starts[:first], starts[first:])
    ends = []
    for group in (head, rest) if len(rest) else (head,):
        x0 = _screened(obj, group, e_ref, maxiter, candidates)
        n_it, end = _polish_several(obj, x0, nodes, e_ref, maxiter, candidates, kink_rounds)
        nit += n_it
        ends.append(end)
    return candidates, nit, ends


def _screened(
    obj: BatchObjective,
    starts: np.ndarray,
    e_ref: float,
    maxiter: int,
    candidates: list[np.ndarray],
) -> np.ndarray:
    """The start to polish: the only one, or the best after a short SQP each (a candidate)."""
    if len(starts) == 1:
        return starts[0]
    x0 = active_set.screen_starts(obj, starts, COARSE_NODES, e_ref, maxiter)
    candidates.append(x0)
    return x0


def _polish_several(
    obj: BatchObjective,
    x0: np.ndarray,
    nodes: int,
    e_ref: float,
    maxiter: int,
    candidates: list[np.ndarray],
    kink_rounds: int = KINK_ROUNDS,
) -> tuple[int, PolishEnd]:
    """:func:`polish` of several free joints from one start ``x0`` (appends to ``candidates``).

    Returns:
        ``(iterations, end)``.
    """
    messages: list[str] = []
    nit = 0
    if VALLEY_ITER:
        # a quasi-Newton run in the box first, blind to the kinks: it travels down
        # valleys that cross many of them fast; the cell descent then settles exactly
        sol = _joint_polish(obj, x0, SEARCH_NODES, e_ref, VALLEY_ITER)
        nit += int(sol.nit)
        x0 = sol.x.reshape(x0.shape)
        candidates.append(x0)
    out = active_set.polish_active_set(
        obj, x0, nodes, e_ref, maxiter, _stencil_improvement, search_nodes=SEARCH_NODES
    )
    candidates.append(out.x)
    if out.converged:
        return nit + out.nit, PolishEnd(True, messages, Certificate(True, out.kkt, out.x))
    # a kink the cells do not know (two added laws' breakpoints meeting):
    # the pattern search of block-Newton creeps along it, then the stencil again
    xs, n_it = _block_newton(obj, out.x[None], nodes, max_iter=4 * KINK_ITER, h0=1e-3)
    x = xs[0]
    better = _stencil_improvement(obj, x, nodes)
    for _ in range(kink_rounds if better is not None else 0):
        # still creeping along the kink: on along the stencil's step (never higher)
        x = _along(obj, x, better, nodes)
        n_it += 1
        better = _stencil_improvement(obj, x, nodes)
        if better is None:
            break
    ok = better is None
    candidates.append(x)
    kkt = active_set.kkt_at(obj, x, nodes, e_ref)
    if not ok:
        messages.append(out.message)
    return nit + out.nit + n_it, PolishEnd(ok, messages, Certificate(ok, kkt, x))
