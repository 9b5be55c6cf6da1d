r"""Active-set polish of the paper's law on N joints (several free joints).

The energy is smooth in the added laws' own parameters ``(alpha_k, h1_k)``;
what is not smooth is the box reparametrisation ``h1 = u ub(alpha)`` used by
the coarse search, because ``ub(alpha)`` is the minimum over the breakpoints
where the summed velocity can peak. Here the speed limit is written as that
set of smooth constraints instead,

.. math::

    |v_{ref,k}(t_b) + h_{1,k}\, s_k(t_b; \alpha_k)| \le \dot q_{lim,k}
    \qquad t_b \in \{r\alpha, \alpha - r\alpha, \alpha + r(T-\alpha),
    T - r(T-\alpha), T_a, T - T_a\},

(the velocity is piecewise linear, so it peaks at a breakpoint; at 0,
``alpha`` and T the added law is at rest), the position limits by the exact
extremes of the piecewise-quadratic position, and SLSQP (an active-set SQP
method) solves the problem in ``(alpha / T, h1 / v_lim)``. An optimum where
two speed constraints bind at once is a vertex of that set, where SQP
converges and a quasi-Newton method on the box stalls.

First-order certificate: at the returned point the objective's gradient is
projected on the cone of the active constraints' normals (non-negative
least squares); :func:`kkt_residual` is the norm of what is left, relative
to the gradient's norm.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np

from ... import _jit
from ..._threads import single_threaded_blas
from ...laws.double_trapezoid import double_trapezoid, double_trapezoid_breakpoints
from ...laws.lobe import lobe
from ...problem import ALPHA_RANGE, SPEED_MARGIN, PTPProblem
from .limit_rows import limit_rows

FD_STEP = 1e-7
"""Forward-difference step in the scaled variables ``(alpha / T, h1 / v_lim)``."""

SQP_FTOL = 1e-12
"""SLSQP's ``ftol`` in each order cell (on ``E / E_ref``)."""

ACTIVE_TOL = 1e-7
"""A scaled constraint below this counts as active in the KKT check."""


@dataclass(frozen=True)
class Constraints:
    """Speed and position constraints of the free joints, vectorised.

    ``values(z)`` maps scaled variables of shape ``(K, 2 nf)`` (first the
    ``nf`` values of ``alpha / T``, then ``h1 / v_lim``) to constraint values
    ``(K, n_con)``, each ``>= 0`` when satisfied (scaled by the limit).
    """

    problem: PTPProblem
    vlim: np.ndarray  # (nf,) speed limit with margin [rad/s]
    vpk: np.ndarray  # (nf,) reference peak speed (signed) [rad/s]
    q0: np.ndarray  # (nf,) start [rad]
    lo: np.ndarray  # (nf,) lower limit [rad]
    hi: np.ndarray  # (nf,) upper limit [rad]
    pos: np.ndarray  # (nf,) bool: position limits that can bind
    amax: np.ndarray | None = None  # (nf,) acceleration limit with margin [rad/s^2]; None: none

    @classmethod
    def of(cls, problem: PTPProblem) -> Constraints:
        """The constraints of ``problem``'s free joints."""
        free = list(problem.free)
        vlim = problem.robot.velocity_limit[free] * (1 - SPEED_MARGIN)
        vpk = np.array([problem.base(k).peak_velocity for k in free])
        q0 = np.array([problem.base(k).start for k in free])
        disp = np.array([problem.base(k).displacement for k in free])
        lo, hi = problem.robot.lower[free], problem.robot.upper[free]
        # the added displacement is at most 2 v_lim T in size: limits farther
        # than that from the reference's range cannot bind
        reach = 2 * vlim * problem.duration
        pos = (lo > np.minimum(q0, q0 + disp) - reach) | (hi < np.maximum(q0, q0 + disp) + reach)
        alim = problem.robot.acceleration_limit
        amax = None
        if alim is not None and np.isfinite(np.asarray(alim)[free]).any():
            amax = np.asarray(alim)[free] * (1 - SPEED_MARGIN)
        return cls(problem, vlim, vpk, q0, lo, hi, pos, amax)

    def unscale(self, z: np.ndarray, clip: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """``(alpha [s], h1 [rad/s])``, each ``(K, nf)``, from scaled ``z``.

        ``clip``: ``alpha / T`` held inside ``ALPHA_RANGE`` first (the objective's rows).
        """
        nf = len(self.vlim)
        a = np.clip(z[:, :nf], *ALPHA_RANGE) if clip else z[:, :nf]
        return a * self.problem.duration, z[:, nf:] * self.vlim

    def scale(self, alpha: np.ndarray, h1: np.ndarray) -> np.ndarray:
        """Scaled variables ``(K, 2 nf)`` from ``alpha`` and ``h1``."""
        return np.concatenate([alpha / self.problem.duration, h1 / self.vlim], axis=-1)

    def values(self, z: np.ndarray) -> np.ndarray:
        """Constraint values ``(K, n_con)``, ``>= 0`` when satisfied."""
        p = self.problem
        T, Ta, r = p.duration, p.accel_time, p.accel_ratio
        alpha, h1 = self.unscale(np.atleast_2d(z))
        if self.amax is None and _jit.enabled(p.robot.n_joints):  # compiled (limit_rows.py)
            args = (self.vpk, self.vlim, self.q0, self.lo, self.hi, self.pos)
            return limit_rows(alpha, h1, T, Ta, r, *args)
        a = alpha[..., None]
        rest = T - a
        tb = np.concatenate(
            [
                r * a,
                a - r * a,
                a + r * rest,
                T - r * rest,
                np.broadcast_to(np.array([Ta, T - Ta]), alpha.shape + (2,)),
            ],
            axis=-1,
        )  # (K, nf, 6)
        _, s, _ = double_trapezoid(tb, T, a, 1.0, r)
        _, unit, _ = lobe(tb, 0.0, T, Ta / T, 1.0)
        v = self.vpk[:, None] * unit + h1[..., None] * s
        lim = self.vlim[:, None]
        out = [((lim - v) / lim).reshape(len(alpha), -1), ((lim + v) / lim).reshape(len(alpha), -1)]
        if np.any(self.pos):
            qmin, qmax = self.position_range(alpha, h1)
            width = np.where(np.isfinite(self.hi - self.lo), self.hi - self.lo, 1.0)
            sel = self.pos
            out.append(((self.hi - qmax) / width)[:, sel])
            out.append(((qmin - self.lo) / width)[:, sel])
        if self.amax is not None:
            out += self.accel_values(alpha, h1)
        return np.concatenate(out, axis=1)

    def sorted_breakpoints(self, alpha: np.ndarray, extra: list[float]) -> np.ndarray:
        """The added laws' breakpoints and ``extra`` [s], sorted, ``(K, nf, 7 + len(extra))``."""
        p = self.problem
        T, r = p.duration, p.accel_ratio
        return np.sort(
            np.concatenate(
                [
                    double_trapezoid_breakpoints(T, alpha[..., None], r)[..., 0, :],
                    np.broadcast_to(np.array(extra), alpha.shape + (len(extra),)),
                ],
                axis=-1,
            ),
            axis=-1,
        )

    def accel_values(self, alpha: np.ndarray, h1: np.ndarray) -> list[np.ndarray]:
        """``(a_max - a) / a_max`` and ``(a_max + a) / a_max`` on every piece of the
        joints with an acceleration limit (accelerations are constant between
        the breakpoints of both laws: exact at the pieces' midpoints)."""
        p = self.problem
        T, Ta, r = p.duration, p.accel_time, p.accel_ratio
        a = alpha[..., None]
        tb = self.sorted_breakpoints(alpha, [0.0, Ta, T - Ta, T])  # (K, nf, 11)
        mid = 0.5 * (tb[..., 1:] + tb[..., :-1])
        _, _, s_acc = double_trapezoid(mid, T, a, 1.0, r)
        _, _, ref_acc = lobe(mid, 0.0, T, Ta / T, 1.0)
        acc = self.vpk[:, None] * ref_acc + h1[..., None] * s_acc
        assert self.amax is not None
        sel = np.isfinite(self.amax)
        lim = self.amax[sel][:, None]
        K = len(alpha)
        return [
            ((lim - acc[:, sel]) / lim).reshape(K, -1),
            ((lim + acc[:, sel]) / lim).reshape(K, -1),
        ]

    def position_range(self, alpha: np.ndarray, h1: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Exact ``(min_t q, max_t q)`` of each free joint, each ``(K, nf)``.

        Position is piecewise quadratic: its extremes are at the breakpoints
        of both laws or where the (piecewise linear) velocity crosses zero.
        """
        p = self.problem
        T, Ta, r = p.duration, p.accel_time, p.accel_ratio
        a = alpha[..., None]
        tb = self.sorted_breakpoints(alpha, [Ta, T - Ta])  # (K, nf, 9)

        def state(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            d, s, _ = double_trapezoid(t, T, a, 1.0, r)
            dref, unit, _ = lobe(t, 0.0, T, Ta / T, 1.0)
            q = self.q0[:, None] + self.vpk[:, None] * dref + h1[..., None] * d
            return q, self.vpk[:, None] * unit + h1[..., None] * s

        qb, vb = state(tb)
        v0, v1 = vb[..., :-1], vb[..., 1:]
        cross = v0 * v1 < 0
        with np.errstate(divide="ignore", invalid="ignore"):
            frac = np.where(cross, v0 / (v0 - v1), 0.0)
        tz = tb[..., :-1] + frac * np.diff(tb, axis=-1)
        qz, _ = state(tz)
        qall = np.concatenate([qb, qz], axis=-1)
        return qall.min(axis=-1), qall.max(axis=-1)

    def jacobian(self, z: np.ndarray) -> np.ndarray:
        """``d values / d z`` of shape ``(n_con, 2 nf)`` at one point ``z``.

        Each joint's constraints depend on that joint's two variables only,
        so two perturbations (all ``alpha`` at once, all ``h1`` at once) give
        every column: central differences, no inverse dynamics involved.
        """
        nf = len(self.vlim)
        h = 1e-7
        Z = np.repeat(z[None], 4, axis=0)
        Z[0, :nf] += h
        Z[1, :nf] -= h
        Z[2, nf:] += h
        Z[3, nf:] -= h
        C = self.values(Z)
        da = (C[0] - C[1]) / (2 * h)
        dh = (C[2] - C[3]) / (2 * h)
        owner = self.owner()
        J = np.zeros((C.shape[1], 2 * nf))
        rows = np.arange(C.shape[1])
        J[rows, owner] = da
        J[rows, nf + owner] = dh
        return J

    def owner(self) -> np.ndarray:
        """Free-joint index of each constraint row (read only: the same array on every call)."""
        return self._owner

    @cached_property
    def _owner(self) -> np.ndarray:
        nf = len(self.vlim)
        speed = np.repeat(np.arange(nf), 6)
        parts = [speed, speed]
        if np.any(self.pos):
            idx = np.flatnonzero(self.pos)
            parts += [idx, idx]
        if self.amax is not None:
            acc = np.repeat(np.flatnonzero(np.isfinite(self.amax)), 10)
            parts += [acc, acc]
        out = np.concatenate(parts)
        out.setflags(write=False)
        return out


PROBE = 1e-4
"""Step in ``alpha / T`` across a kink, of the points probed beyond a cell's wall."""

SCREEN_ITER = 12
"""SQP iterations each start gets before the best one is polished (see :func:`screen_starts`)."""

CROSS_JOINT_WALLS = False
"""Also treat coinciding breakpoints of two added laws as cell walls (measured: no lower
energies on ur5 moves, 2.5x the cost; kinks between added laws are smaller)."""

CELL_ITER = 40
"""SQP iterations allowed in one order cell (a cell whose SQP does not settle by then is
left to the walk, the stencil check and the pattern search)."""

MAX_MOVES = 16
"""Most moves from one order cell to a neighbour in one descent."""


@dataclass(frozen=True)
class Breakpoints:
    """Every breakpoint of every law as an affine function of ``a = alpha / T``.

    The accelerations jump at the breakpoints: the reference's ``Ta`` and
    ``T - Ta`` (shared by all joints) and the five interior breakpoints of
    each added law, ``T (c a_f + d)``. Where two breakpoints of different
    laws coincide, the energy has a kink (the jump of one law's acceleration
    meets the other's, through the inertia matrix and the copper loss);
    while their sorted order stays fixed it is smooth. An *order cell* is
    the polyhedron of ``a`` that keeps one order: consecutive differences
    ``>= 0``, linear in ``a``.
    """

    coef: np.ndarray  # (L, nf): d t / d a, in units of T
    offset: np.ndarray  # (L,): t at a = 0, in units of T

    @classmethod
    def of(cls, problem: PTPProblem) -> Breakpoints:
        """The breakpoints of ``problem``'s free joints and of its reference."""
        nf = len(problem.free)
        T, Ta, r = problem.duration, problem.accel_time, problem.accel_ratio
        c = np.array([r, 1 - r, 1.0, 1 - r, r])
        d = np.array([0.0, 0.0, 0.0, r, 1 - r])
        coef = np.zeros((5 * nf + 2, nf))
        for f in range(nf):
            coef[5 * f : 5 * f + 5, f] = c
        offset = np.concatenate([np.tile(d, nf), [Ta / T, 1 - Ta / T]])
        return cls(coef, offset)

    def times(self, a: np.ndarray) -> np.ndarray:
        """Breakpoint times over T, ``(L,)``, at ``a`` ``(nf,)``."""
        return self.coef @ a + self.offset

    def cell(self, a: np.ndarray, cross: bool | None = None) -> np.ndarray:
        """The order cell of ``a``: rows ``[G | g]`` with ``G a + g >= 0`` inside.

        With ``cross`` (default :data:`CROSS_JOINT_WALLS`) off, only the order of
        each added law's breakpoints relative to the reference's counts
        (the reference's jumps are shared by every joint's torque, so those
        kinks are the large ones); otherwise the order of all breakpoints.
        """
        t = self.times(a)
        nf = self.coef.shape[1]
        groups = (
            [np.arange(len(t))]
            if (CROSS_JOINT_WALLS if cross is None else cross)
            else [np.r_[5 * f : 5 * f + 5, len(t) - 2, len(t) - 1] for f in range(nf)]
        )
        rows = []
        for idx in groups:
            order = idx[np.argsort(t[idx], kind="stable")]
            G = self.coef[order[1:]] - self.coef[order[:-1]]
            g = self.offset[order[1:]] - self.offset[order[:-1]]
            keep = np.any(G != 0, axis=1)  # two breakpoints of one law never swap
            rows.append(np.column_stack([G[keep], g[keep]]))
        return np.concatenate(rows, axis=0)


def order_values(cell: np.ndarray, a: np.ndarray) -> np.ndarray:
    """``G a + g`` of an order cell at ``a`` (``>= 0`` inside)."""
    return cell[:, :-1] @ a + cell[:, -1]


def kink_probes(cell: np.ndarray, a: np.ndarray, step: float = PROBE) -> list[np.ndarray]:
    """Values of ``a`` just across each active wall of ``cell``.

    For every pair of breakpoints that coincide at ``a``, each ``alpha`` the
    pair depends on is moved by ``step`` in the direction that swaps them.
    """
    vals = order_values(cell, a)
    out = []
    for row in np.flatnonzero(np.abs(vals) < 1e-10):
        for f in np.flatnonzero(cell[row, :-1]):
            b = a.copy()
            b[f] -= np.sign(cell[row, f]) * step
            if ALPHA_RANGE[0] <= b[f] <= ALPHA_RANGE[1]:
                out.append(b)
    return out


def box_to_scaled(obj: Any, cons: Constraints, X: np.ndarray) -> np.ndarray:
    """Scaled ``(alpha / T, h1 / v_lim)`` of box points ``X`` ``(K, nf, 2)``."""
    alpha, h1 = obj.parameters(X)
    return cons.scale(alpha, h1)


def scaled_to_box(obj: Any, cons: Constraints, z: np.ndarray) -> np.ndarray:
    """Box coordinates ``(K, nf, 2)`` of scaled points (``u`` clipped to [-1, 1])."""
    p = obj.problem
    alpha, h1 = cons.unscale(np.atleast_2d(z))
    alpha = np.clip(alpha, ALPHA_RANGE[0] * p.duration, ALPHA_RANGE[1] * p.duration)
    lb, ub = p.h1_bounds(p.free, alpha)
    with np.errstate(divide="ignore", invalid="ignore"):
        u = np.where(h1 >= 0, np.where(ub > 0, h1 / ub, 0.0), np.where(lb < 0, -h1 / lb, 0.0))
    return np.stack([alpha / p.duration, np.clip(u, -1.0, 1.0)], axis=-1)


class ScaledObjective:
    """Energy over ``E_ref`` in scaled variables, with batched one-sided differences.

    Attributes:
        cell: The current order cell; differences are taken on the side of
            each coordinate that stays inside it (a step across a wall would
            see the other side's slope of the kink).
        nit: Gradients computed.
    """

    def __init__(self, obj: Any, cons: Constraints, nodes: int, scale: float) -> None:
        self.obj, self.cons, self.nodes, self.scale = obj, cons, nodes, scale
        self._cache: dict[bytes, float] = {}
        self.nit = 0
        self.cell: np.ndarray | None = None

    def values(self, Z: np.ndarray) -> np.ndarray:
        """Scaled energies of the rows of ``Z`` (``alpha`` held inside ALPHA_RANGE)."""
        alpha, h1 = self.cons.unscale(Z, clip=True)
        return self.obj.energy_ah(alpha, h1, self.nodes) / self.scale

    def fun(self, z: np.ndarray) -> float:
        """Scaled energy at one point (cached)."""
        key = z.tobytes()
        if key not in self._cache:
            self._cache[key] = float(self.values(z[None])[0])
        return self._cache[key]

    def steps(self, z: np.ndarray) -> np.ndarray:
        """Signed difference steps: forward unless that leaves the cell or ALPHA_RANGE."""
        n = z.size
        nf = n // 2
        h = np.full(n, FD_STEP)
        a = z[:nf]
        for f in range(nf):
            b = a.copy()
            b[f] += FD_STEP
            out = b[f] > ALPHA_RANGE[1]
            if self.cell is not None:
                out = out or bool(np.any(order_values(self.cell, b) < -1e-15))
            if out:
                h[f] = -FD_STEP
        return h

    def grad(self, z: np.ndarray) -> np.ndarray:
        """One-sided differences in one batch (the exact gradient if the objective asks)."""
        self.nit += 1
        if getattr(self.obj, "exact_gradient", False):
            g = self.exact_grad(z)
            if g is not None:
                return g
        n = z.size
        h = self.steps(z)
        Z = np.repeat(z[None], n + 1, axis=0)
        Z[np.arange(1, n + 1), np.arange(n)] += h
        E = self.values(Z)
        self._cache[z.tobytes()] = float(E[0])
        return (E[1:] - E[0]) / h

    def exact_grad(self, z: np.ndarray) -> np.ndarray | None:
        """The gradient from one motion (:func:`~.gradient.energy_gradient`), where it applies.

        ``None`` outside ``ALPHA_RANGE`` (:meth:`values` clips there), on a
        wall of the order cell and where the gradient module says so; the
        value it computes is :meth:`fun`'s, to the bit, and is cached.
        """
        nf = z.size // 2
        if np.any(z[:nf] < ALPHA_RANGE[0]) or np.any(z[:nf] > ALPHA_RANGE[1]):
            return None
        alpha, h1 = self.cons.unscale(z[None])
        value, g = self.obj.value_and_gradient_ah(alpha, h1, self.nodes)
        self._cache[z.tobytes()] = value / self.scale
        if g is None:
            return None
        return (
            np.concatenate([g[0] * self.obj.problem.duration, g[1] * self.cons.vlim]) / self.scale
        )


def linear_rows(cell: np.ndarray | None, nf: int) -> tuple[np.ndarray, np.ndarray]:
    """``ALPHA_RANGE`` and an order cell as rows ``G z + g >= 0`` for SLSQP.

    A wall between an added law's breakpoint and the reference's bounds one
    ``alpha`` alone: all such walls and ``ALPHA_RANGE`` are folded into one
    lower and one upper bound per ``alpha`` (parallel rows make SLSQP's
    subproblem degenerate: 3.9 ms instead of 0.014 ms per call, measured);
    walls between two added laws stay rows of their own. Rows, not
    ``bounds=``: scipy's SLSQP is ~35x slower per iteration with bounds
    (measured, scipy 1.17), and linear rows are met exactly by every step.
    """
    lo, hi = np.full(nf, ALPHA_RANGE[0]), np.full(nf, ALPHA_RANGE[1])
    general = np.zeros((0, nf + 1))
    if cell is not None and len(cell):
        nonzero = cell[:, :-1] != 0
        single = nonzero.sum(axis=1) == 1
        for row in cell[single]:
            f = int(np.flatnonzero(row[:-1])[0])
            bound = -row[-1] / row[f]
            if row[f] > 0:
                lo[f] = max(lo[f], bound)
            else:
                hi[f] = min(hi[f], bound)
        general = cell[~single]
    eye = np.hstack([np.eye(nf), np.zeros((nf, nf))])
    G = np.vstack([eye, -eye, np.hstack([general[:, :-1], np.zeros((len(general), nf))])])
    g = np.concatenate([-lo, hi, general[:, -1]])
    return G, g


def slsqp_polish(
    sobj: ScaledObjective,
    z0: np.ndarray,
    maxiter: int,
    cell: np.ndarray | None,
    extra: list[dict[str, Any]] | None = None,
) -> tuple[np.ndarray, int, str]:
    """SLSQP from ``z0`` in one order cell, under the speed and position limits.

    ``extra``: more SLSQP constraints (scipy's dicts), e.g. the clearance of
    :mod:`~ptpopt.optimize.double_trapezoid.clearance`.

    Returns:
        ``(z, iterations, scipy message)``; ``z`` may violate a limit by
        SLSQP's tolerance: callers map it back into the box.
    """
    from scipy.optimize import minimize  # imported here: scipy.optimize is slow to import

    cons = sobj.cons
    nf = len(cons.vlim)
    z0 = np.concatenate([np.clip(z0[:nf], *ALPHA_RANGE), z0[nf:]])
    sobj.cell = cell
    G, g = linear_rows(cell, nf)
    constraints = [
        {"type": "ineq", "fun": lambda z: cons.values(z[None])[0], "jac": cons.jacobian},
        {"type": "ineq", "fun": lambda z: G @ z + g, "jac": lambda z: G},
        *(extra or []),
    ]
    with single_threaded_blas():  # also holds scipy's own OpenBLAS, loaded with minimize
        sol = minimize(
            sobj.fun,
            z0,
            jac=sobj.grad,
            method="SLSQP",
            constraints=constraints,
            options={"maxiter": min(maxiter, CELL_ITER), "ftol": SQP_FTOL},
        )
    return np.asarray(sol.x, dtype=float), int(sol.nit), str(sol.message)


def cell_descent(
    sobj: ScaledObjective, z: np.ndarray, bps: Breakpoints, maxiter: int
) -> tuple[np.ndarray, str]:
    """SQP in the order cell of ``z``; across a kink into a neighbour cell while that is lower.

    A solution on a wall of its cell sits on a kink of the energy. The
    points just across every active wall (same box coordinate ``u``, so
    feasible) are evaluated in one batched call, and SQP continues in the
    cell of the lowest, if it is lower; this repeats until no probe is.
    """
    obj, cons = sobj.obj, sobj.cons
    nf = len(cons.vlim)
    cell = bps.cell(z[:nf])
    z, _, message = slsqp_polish(sobj, z, maxiter, cell)
    fz = sobj.fun(z)
    for _ in range(MAX_MOVES):
        xb = scaled_to_box(obj, cons, z[None])[0]
        probes = []
        for a in kink_probes(cell, z[:nf]):
            y = xb.copy()
            y[:, 0] = a
            probes.append(y)
        if not probes:
            break
        E = obj(np.stack(probes), sobj.nodes) / sobj.scale
        k = int(np.argmin(E))
        if E[k] >= fz * (1 - 1e-12):
            break
        zn = box_to_scaled(obj, cons, probes[k][None])[0]
        ncell = bps.cell(zn[:nf])
        zn, _, msg = slsqp_polish(sobj, zn, maxiter, ncell)
        fn = sobj.fun(zn)
        if fn >= fz * (1 - 1e-12):
            break

        z, fz, cell, message = zn, fn, ncell, msg
    sobj.cell = cell
    return z, message


def nnls(A: np.ndarray, b: np.ndarray, max_iter: int = 200) -> np.ndarray:
    """``argmin |A x - b|`` over ``x >= 0`` (Lawson and Hanson's active-set method).

    Small problems only (the active constraints of one point); written here
    so that the one-joint search does not import ``scipy.optimize``.
    """
    m, n = A.shape
    x = np.zeros(n)
    passive = np.zeros(n, dtype=bool)
    tol = 1e-12 * max(1.0, float(np.abs(A).max(initial=0.0)) * float(np.abs(b).max(initial=0.0)))
    for _ in range(max_iter):
        w = A.T @ (b - A @ x)
        if passive.all() or np.max(np.where(passive, -np.inf, w)) <= tol:
            break
        passive[int(np.argmax(np.where(passive, -np.inf, w)))] = True
        while True:
            z = np.zeros(n)
            z[passive] = np.linalg.lstsq(A[:, passive], b, rcond=None)[0]
            if np.all(z[passive] > 0):
                x = z
                break
            neg = passive & (z <= 0)
            step = np.min(x[neg] / (x[neg] - z[neg]))
            x = x + step * (z - x)
            passive &= x > 1e-15
    return x


def kkt_residual(sobj: ScaledObjective, z: np.ndarray) -> float:
    """First-order (KKT) residual of the constrained problem at ``z``.

    The gradient ``g`` of ``E / E_ref`` in the scaled variables (one-sided
    into the current cell) is fitted by non-negative combinations of the
    normals of the active constraints: speed and position limits, the bounds
    on ``alpha`` and the active walls of the order cell (kinks, where the
    one-sided slopes differ). Returned: ``|g - J^T lambda|``, in units of
    ``E_ref`` per unit of ``alpha / T`` and ``h1 / v_lim``; 0 at a KKT point.
    To first order, no feasible step of length ``d`` in those units lowers
    the energy by more than ``residual * d * E_ref``. The forward differences
    put a floor of about 1e-5 under it.
    """
    cons = sobj.cons
    nf = len(cons.vlim)
    g = sobj.grad(z)
    sobj.nit -= 1  # a check, not an iteration
    c = cons.values(z[None])[0]
    normals = [cons.jacobian(z)[c < ACTIVE_TOL]]
    eye = np.eye(2 * nf)
    normals.append(eye[:nf][z[:nf] <= ALPHA_RANGE[0] + 1e-9])
    normals.append(-eye[:nf][z[:nf] >= ALPHA_RANGE[1] - 1e-9])
    if sobj.cell is not None and len(sobj.cell):
        walls = np.abs(order_values(sobj.cell, z[:nf])) < 1e-9
        normals.append(np.hstack([sobj.cell[walls, :-1], np.zeros((int(walls.sum()), nf))]))
    A = np.concatenate(normals, axis=0)
    if len(A) == 0:
        return float(np.linalg.norm(g))
    lam = nnls(A.T, g)
    return float(np.linalg.norm(g - A.T @ lam))


@dataclass(frozen=True)
class PolishOutcome:
    """What :func:`polish_active_set` found.

    Attributes:
        x: Box coordinates ``(nf, 2)`` of the best point.
        nit: SQP iterations (gradients computed).
        converged: Passed the stencil check (no nearby feasible point lower).
        kkt: KKT residual at ``x`` (see :func:`kkt_residual`).
        message: Why it stopped, when not converged.
    """

    x: np.ndarray
    nit: int
    converged: bool
    kkt: float
    message: str


def screen_starts(
    obj: Any, starts: np.ndarray, nodes: int, scale: float, maxiter: int
) -> np.ndarray:
    """The best of several starts after a short, cheap SQP from each.

    Each start gets :data:`SCREEN_ITER` SQP iterations in its order cell on
    ``nodes`` (few) Gauss-Legendre nodes; the lowest end point (on the same
    quadrature) is returned, in box coordinates.
    """
    if len(starts) == 1:
        return starts[0]
    cons = Constraints.of(obj.problem)
    bps = Breakpoints.of(obj.problem)
    nf = len(cons.vlim)
    cheap = ScaledObjective(obj, cons, nodes, scale)
    ends = []
    for x in starts:
        z = box_to_scaled(obj, cons, x[None])[0]
        z, _, _ = slsqp_polish(cheap, z, min(maxiter, SCREEN_ITER), bps.cell(z[:nf]))
        ends.append(scaled_to_box(obj, cons, z[None])[0])
    E = obj(np.stack(ends), nodes)
    return ends[int(np.argmin(E))]


def polish_active_set(
    obj: Any,
    x0: np.ndarray,
    nodes: int,
    scale: float,
    maxiter: int,
    stencil: Any,
    search_nodes: int | None = None,
    rounds: int = 3,
) -> PolishOutcome:
    """Cell descent from the box point ``x0``, then the stencil check.

    The descent runs on ``search_nodes`` Gauss-Legendre nodes per piece
    (cheaper); one SQP in the cell it ends in follows on ``nodes``. A point
    is accepted when ``stencil(obj, x, nodes)`` finds no lower feasible
    point nearby; a lower stencil point restarts the descent (``rounds``).

    Args:
        obj: The :class:`~ptpopt.optimize.BatchObjective`.
        x0: Start in box coordinates ``(nf, 2)``.
        nodes: Gauss-Legendre nodes per piece of the final energies.
        scale: Energy scale in [J] (the reference's energy).
        maxiter: SQP iteration limit of each cell.
        stencil: ``stencil(obj, x, nodes) -> lower point or None``.
        search_nodes: Nodes per piece of the descent (default ``nodes``).
        rounds: Restarts from a lower stencil point.
    """
    cons = Constraints.of(obj.problem)
    bps = Breakpoints.of(obj.problem)
    nf = len(cons.vlim)
    x = np.asarray(x0, dtype=float)
    sobj = ScaledObjective(obj, cons, nodes, scale)
    z = box_to_scaled(obj, cons, x[None])[0]
    cheap = None
    if search_nodes is not None and search_nodes < nodes:
        cheap = ScaledObjective(obj, cons, search_nodes, scale)
        z, message = cell_descent(cheap, z, bps, maxiter)
        sobj.nit = cheap.nit
        sobj.cell = cheap.cell  # the stencil below judges on the final quadrature
    else:
        z, message = cell_descent(sobj, z, bps, maxiter)
    candidates = [x, scaled_to_box(obj, cons, z[None])[0]]
    for _ in range(rounds):
        E = obj(np.stack(candidates), nodes)
        x = candidates[int(np.argmin(E))]
        better = stencil(obj, x, nodes)
        zx = box_to_scaled(obj, cons, x[None])[0]
        if better is None:
            sobj.cell = bps.cell(zx[:nf], cross=True)  # every kink counts in the check
            return PolishOutcome(x, sobj.nit, True, kkt_residual(sobj, zx), "")
        # descend again on the cheaper quadrature; the stencil judges on the final one
        descent = cheap if cheap is not None else sobj
        z, message = cell_descent(descent, box_to_scaled(obj, cons, better[None])[0], bps, maxiter)
        sobj.nit = descent.nit
        candidates = [better, scaled_to_box(obj, cons, z[None])[0]]
    E = obj(np.stack(candidates), nodes)
    x = candidates[int(np.argmin(E))]
    zx = box_to_scaled(obj, cons, x[None])[0]
    sobj.cell = bps.cell(zx[:nf], cross=True)
    kkt = kkt_residual(sobj, zx)
    return PolishOutcome(
        x, sobj.nit, False, kkt, f"no stationary point found (SLSQP: {message}; KKT {kkt:.2g})"
    )


def kkt_at(obj: Any, x: np.ndarray, nodes: int, scale: float) -> float:
    """:func:`kkt_residual` at the box point ``x`` ``(nf, 2)``, in its order cell."""
    cons = Constraints.of(obj.problem)
    sobj = ScaledObjective(obj, cons, nodes, scale)
    z = box_to_scaled(obj, cons, np.asarray(x, dtype=float)[None])[0]
    sobj.cell = Breakpoints.of(obj.problem).cell(z[: len(cons.vlim)], cross=True)
    return kkt_residual(sobj, z)
