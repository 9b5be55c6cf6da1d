r"""The exact gradient of the search's energy in the added laws' parameters.

:class:`~.search.BatchObjective` integrates the drawn energy on pieces
between the sorted breakpoints of the reference and of every added law,
with a fixed Gauss-Legendre rule. Inside an order cell (a fixed sorted order
of the breakpoints, see :mod:`.active_set`) that sum is a smooth function
of ``(alpha_f, h1_f)``; :func:`energy_gradient` computes its derivative
from one motion instead of ``1 + 2 n_free`` motions by differences:

.. math::

    \frac{dE}{d\theta} = \sum_{\text{nodes}} \Big(
        g_q \cdot \frac{dq}{d\theta} + g_{\dot q} \cdot \frac{d\dot q}{d\theta}
        + g_{\ddot q} \cdot \frac{d\ddot q}{d\theta} \Big)
      + \sum_{\text{pieces}} \frac{E_p}{h_p} \frac{dh_p}{d\theta}

- ``g``: ``dE/dtau`` and ``dE/dqdot`` at the nodes
  (:func:`ptpopt.energy.gradient.node_sensitivities`), ``dE/dtau`` pulled
  back through the RNEA by its exact vector-Jacobian product
  (:meth:`~ptpopt.model.robot.Robot.rnea_vjp`);
- ``d(q, qdot, qddot)/dtheta`` at a node: the added law's own partial
  derivatives (closed form, below) plus, for ``alpha``, the node's motion
  (breakpoints, hence pieces and nodes, move with ``alpha``): ``qdot dt``,
  ``qddot dt`` (the acceleration is constant inside a piece);
- ``E_p / h_p``: the fixed-rule integral is homogeneous in each piece's
  half-length ``h_p``.

A trapezoidal lobe of start ``s``, length ``L`` and height ``h`` at a fixed
time ``t`` (``tau = t - s``): ``d/dh`` is the unit-height lobe, ``d/ds =
-(qdot, qddot, 0)``, ``d/dL = (d/L - qdot tau/L, -qddot tau/L, -qddot/L)``.
The added law is the lobes ``(0, alpha, h1)`` and ``(alpha, T - alpha,
-h1 alpha/(T - alpha))``.

Where the compiled loops run (:func:`ptpopt._jit.enabled`), the pieces and
node states are the value's own (:func:`~.states.candidate_nodes`) and the
last pass (the nodes' motion, the pieces' lengths, the laws' partial
derivatives and their sums) is one compiled loop, :func:`_pullback`: the
numpy path's numbers to rounding (``tests/optimize/test_gradient.py``), at
about 60 % of its time (``dev/bench/gradient_cost.py``).

Returns ``None`` where this does not apply, and the caller takes
differences: a drive with an inductance; a breakpoint on another (a wall:
the one-sided derivative is the cell's); a Coulomb step inside a piece (a
joint with Coulomb friction reversing between breakpoints, which the energy
integrates by cutting the piece there). ``tests/optimize/test_gradient.py``
holds it to central differences of the objective.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ... import _jit
from ..._jit import call, compiler
from ...energy.gradient import differentiable, node_sensitivities
from ...energy.quadrature import quadrature
from ...laws.double_trapezoid import breakpoints_into, double_trapezoid_breakpoints
from ...laws.lobe import lobe, lobe_at
from .states import candidate_nodes, state_function

WALL = 1e-12
"""A piece shorter than this (relative to ``T``) whose length moves with ``alpha`` is a wall."""

REST = 1e-9
"""A speed this small (relative to the joint's largest at the nodes) is read as zero."""


def energy_gradient(
    obj: Any,
    alpha: np.ndarray,
    h1: np.ndarray,
    nodes: int,
    at: tuple[tuple[np.ndarray, ...], np.ndarray] | None = None,
) -> tuple[np.ndarray, np.ndarray] | None:
    """``(dE/dalpha [J/s], dE/dh1 [J s/rad])``, each ``(n_free,)``, of one candidate.

    Args:
        obj: The :class:`~.search.BatchObjective` (its drawn energy, no penalty).
        alpha: Split times [s], ``(1, n_free)``.
        h1: First lobes' heights [rad/s], ``(1, n_free)``.
        nodes: Gauss-Legendre nodes per piece.
        at: Where the compiled loops run, the candidate's
            :func:`~.states.candidate_nodes` and torques ``(1, P, m, nj)`` if the
            caller has them (its value's: the same numbers this would compute).
    """
    p = obj.problem
    robot, drv = p.robot, obj.drives
    if not (differentiable(drv) and robot.has_rnea_vjp):
        return None
    T, r = p.duration, p.accel_ratio
    nf = alpha.shape[1]
    Q = quadrature(nodes)
    compiled = _jit.enabled(robot.n_joints)
    tau = None
    if compiled:  # the value's own pieces and node states, in one compiled call
        if at is None:
            edges, half, q, v, a = candidate_nodes(
                alpha, h1, obj.base_edges, Q.x, T, p.accel_time / T, r,
                obj.vpk, obj.q0, obj.free_index,
            )  # fmt: skip
        else:
            (edges, half, q, v, a), tau = at[0], at[1][0]
        dmid, dhalf = call(
            _compiled()["_piece_slopes"], obj.base_edges,
            np.ascontiguousarray(alpha[0], dtype=float), float(T), float(r),
        )  # fmt: skip
    else:
        edges, dedge = _edges(obj, alpha, r)
        half = 0.5 * (edges[:, 1:] - edges[:, :-1])  # (1, P)
        dhalf = 0.5 * (dedge[1:] - dedge[:-1])  # (P, nf)
        dmid = 0.5 * (dedge[:-1] + dedge[1:])
    if np.any((half[0] <= WALL * T) & np.any(dhalf != 0.0, axis=1)):
        return None
    if compiled:
        q, v, a = q[0], v[0], a[0]  # (P, m, nj)
    else:
        lo, hi = edges[:, :-1], edges[:, 1:]
        t = (lo + hi)[..., None] * 0.5 + half[..., None] * Q.x  # (1, P, m)
        state = state_function(
            edges, alpha, h1, T, p.accel_time / T, r,
            obj.vpk, obj.q0, obj.free_index, obj.mix_added,
        )  # fmt: skip
        q, v, a = (x[0] for x in state(t))  # (P, m, nj)
    P, m, nj = q.shape
    if drv.has_coulomb and _reverses_inside(v, Q.x, drv.coulomb):
        return None
    rows = [x.reshape(P * m, nj) for x in (q, v, a)]
    if tau is None:
        tau = robot.torques(*rows).reshape(P, m, nj)
    _, d_tau, d_vel, per_piece = node_sensitivities(
        tau.transpose(0, 2, 1)[None], v.transpose(0, 2, 1)[None], half, Q, drv, obj.model,
        per_piece=True,
    )  # fmt: skip
    lam = d_tau[0].transpose(0, 2, 1).reshape(P * m, nj)
    _, gq, gv, ga = robot.rnea_vjp(*rows, lam)
    gq, ga = gq.reshape(P, m, nj), ga.reshape(P, m, nj)
    gv = gv.reshape(P, m, nj) + d_vel[0].transpose(0, 2, 1)
    share = per_piece[0] / np.where(half[0] > 0, half[0], np.inf)  # dE/dhalf per piece
    if compiled:  # the rest in one compiled pass over the nodes (_pullback)
        return call(  # type: ignore[no-any-return]
            _compiled()["_pullback"],
            np.ascontiguousarray(edges[0]), Q.x, np.ascontiguousarray(alpha[0], dtype=float),
            np.ascontiguousarray(h1[0], dtype=float), float(T), float(r), obj.free_index,
            np.ascontiguousarray(v), np.ascontiguousarray(a), np.ascontiguousarray(gq),
            np.ascontiguousarray(gv), np.ascontiguousarray(ga), dmid, dhalf, share,
        )  # fmt: skip
    # the nodes' motion with alpha, and the pieces' lengths
    dt = dmid[:, None, :] + dhalf[:, None, :] * Q.x[None, :, None]  # (P, m, nf)
    g_alpha = np.einsum("pm,pmf->f", (gq * v + gv * a).sum(axis=-1), dt)
    g_alpha += share @ dhalf
    # the added laws' own partial derivatives at fixed times
    da, dh = _law_partials(t[0], alpha[0], h1[0], T, r)  # each 3 x (P, m, nf)
    free = obj.free_index
    g_h1 = np.zeros(nf)
    for g, x_a, x_h in zip((gq, gv, ga), da, dh, strict=True):
        g_alpha += np.einsum("pmf,pmf->f", g[..., free], x_a)
        g_h1 += np.einsum("pmf,pmf->f", g[..., free], x_h)
    return g_alpha, g_h1


def _edges(obj: Any, alpha: np.ndarray, r: float) -> tuple[np.ndarray, np.ndarray]:
    """The sorted piece edges ``(1, P + 1)`` and their derivatives in ``alpha`` ``(P + 1, nf)``.

    The same edges as :meth:`~.search.BatchObjective.evaluate_ah`: the base
    edges and each added law's five inner breakpoints ``r alpha``,
    ``(1 - r) alpha``, ``alpha``, ``alpha + r (T - alpha)``, ``T - r (T -
    alpha)``, whose derivatives are ``r, 1 - r, 1, 1 - r, r``.
    """
    T = obj.problem.duration
    nf = alpha.shape[1]
    inner = double_trapezoid_breakpoints(T, alpha, r)[..., 1:-1].reshape(1, -1)
    base = obj.base_edges
    every = np.concatenate([base, inner[0]])
    slopes = np.zeros((every.size, nf))
    per_law = np.array([r, 1.0 - r, 1.0, 1.0 - r, r])
    for f in range(nf):
        slopes[base.size + 5 * f : base.size + 5 * f + 5, f] = per_law
    order = np.argsort(every, kind="stable")
    return every[order][None], slopes[order]


def _piece_slopes(base, alpha, T, r):  # type: ignore[no-untyped-def]
    """``(dmid, dhalf)``, ``(P, nf)`` each: the pieces' midpoints and half-lengths in ``alpha``.

    :func:`_edges`' derivatives, sorted as :func:`~.states.candidate_nodes` sorts
    the same breakpoints (compiled; the inner ones computed as it computes them),
    then the numpy path's ``0.5 (d[:-1] + d[1:])`` and ``0.5 (d[1:] - d[:-1])``.
    A stable sort of the same values: the same order, ties included (a tie whose
    pieces' lengths move is a wall, which :func:`energy_gradient` hands back).
    """
    nf = alpha.shape[0]
    B = base.shape[0]
    E = B + 5 * nf
    row = np.empty(E)
    joint = np.full(E, -1)
    slope = np.zeros(E)
    tb = np.empty(7)
    for i in range(B):
        row[i] = base[i]
    for f in range(nf):
        i = B + 5 * f
        breakpoints_into(tb, T, alpha[f], r)
        for e in range(5):
            row[i + e] = tb[e + 1]
        slope[i] = r
        slope[i + 1] = 1.0 - r
        slope[i + 2] = 1.0
        slope[i + 3] = 1.0 - r
        slope[i + 4] = r
        for k in range(5):
            joint[i + k] = f
    order = np.argsort(row, kind="mergesort")
    dedge = np.zeros((E, nf))
    for k in range(E):
        i = order[k]
        if joint[i] >= 0:
            dedge[k, joint[i]] = slope[i]
    dmid = np.empty((E - 1, nf))
    dhalf = np.empty((E - 1, nf))
    for k in range(E - 1):
        for f in range(nf):
            dmid[k, f] = 0.5 * (dedge[k, f] + dedge[k + 1, f])
            dhalf[k, f] = 0.5 * (dedge[k + 1, f] - dedge[k, f])
    return dmid, dhalf


def _pullback(  # type: ignore[no-untyped-def]
    edges, x, alpha, h1, T, r, free, v, a, gq, gv, ga, dmid, dhalf, share
):
    """``(dE/dalpha, dE/dh1)`` from the pulled-back node sensitivities, compiled.

    The numpy path's last steps, node by node: the nodes' motion with
    ``alpha`` (``qdot dt`` and ``qddot dt``, with ``gq``, ``gv``, ``ga`` the
    energy's sensitivities to ``q``, ``qdot``, ``qddot`` at the nodes,
    ``(P, m, nj)``), the pieces' lengths (``share``: each piece's energy over
    its half-length, ``(P,)``) and :func:`_law_partials` (by
    :func:`~ptpopt.laws.lobe.lobe_at`, the same operations as
    :func:`~ptpopt.laws.lobe.lobe`), summed in another order (to rounding).
    """
    P, m, nj = v.shape
    nf = alpha.shape[0]
    g_alpha = np.zeros(nf)
    g_h1 = np.zeros(nf)
    for p in range(P):
        a0 = edges[p]
        b0 = edges[p + 1]
        h = 0.5 * (b0 - a0)
        c = (a0 + b0) * 0.5
        for f in range(nf):
            g_alpha[f] += share[p] * dhalf[p, f]
        for n in range(m):
            t = c + h * x[n]
            w = 0.0
            for j in range(nj):
                w += gq[p, n, j] * v[p, n, j] + gv[p, n, j] * a[p, n, j]
            for f in range(nf):
                g_alpha[f] += w * (dmid[p, f] + dhalf[p, f] * x[n])
                al = alpha[f]
                hh = h1[f]
                rest = T - al
                d1, v1, a1 = lobe_at(t, 0.0, al, r, 1.0)
                d2, v2, a2 = lobe_at(t, al, rest, r, 1.0)
                h2 = -hh * al / rest
                dh2 = -hh * T / rest**2
                s1 = t / al
                s2 = (t - al) / rest
                q_a = hh * (d1 / al - v1 * s1) - h2 * v2 - h2 * (d2 / rest - v2 * s2) + dh2 * d2
                v_a = -hh * a1 * s1 - h2 * a2 + h2 * a2 * s2 + dh2 * v2
                a_a = -hh * a1 / al + h2 * a2 / rest + dh2 * a2
                k = -al / rest
                j = free[f]
                g_alpha[f] += gq[p, n, j] * q_a + gv[p, n, j] * v_a + ga[p, n, j] * a_a
                g_h1[f] += (
                    gq[p, n, j] * (d1 + k * d2) + gv[p, n, j] * (v1 + k * v2)
                    + ga[p, n, j] * (a1 + k * a2)
                )  # fmt: skip
    return g_alpha, g_h1


_compiled = compiler(
    globals(),
    "lobe_at",
    "breakpoints_into",
    "_piece_slopes",
    "_pullback",
    inline=("breakpoints_into",),
)


def _reverses_inside(v: np.ndarray, x: np.ndarray, coulomb: np.ndarray) -> bool:
    """Whether a joint with Coulomb friction reverses strictly inside a piece.

    ``v`` ``(P, m, nj)`` is linear in time inside a piece: its ends follow
    from two nodes ``x[0]``, ``x[1]`` (of ``[-1, 1]``). An end within
    rounding of zero (``T``, where every law stops, reads ``1e-16``) is not
    a reversal inside: the energy's cut there has no length, and the speed
    there does not move with the parameters. (A reversal that is not at such
    an end but within :data:`REST` of one is read the same way: the gradient
    is then one side's of its kink, inside a band that narrow.)
    """
    slope = (v[:, 1] - v[:, 0]) / (x[1] - x[0])
    start = v[:, 0] - slope * (x[0] + 1.0)
    end = v[:, 0] + slope * (1.0 - x[0])
    tiny = REST * np.abs(v).max(axis=(0, 1))  # (nj,)
    inside = (start * end < 0) & (np.abs(start) > tiny) & (np.abs(end) > tiny)
    return bool(np.any(inside & (coulomb > 0)))


def _law_partials(
    t: np.ndarray, alpha: np.ndarray, h1: np.ndarray, T: float, r: float
) -> tuple[tuple[np.ndarray, ...], tuple[np.ndarray, ...]]:
    """``d(q, qdot, qddot)/dalpha`` and ``/dh1`` of each added law at fixed ``t`` ``(P, m)``.

    Returns two triples of ``(P, m, nf)`` arrays (closed form, module docstring).
    """
    tt = t[..., None]  # (P, m, 1)
    rest = T - alpha
    d1, v1, a1 = lobe(tt, 0.0, alpha, r, 1.0)  # unit first lobes
    d2, v2, a2 = lobe(tt, alpha, rest, r, 1.0)  # unit second lobes
    h2 = -h1 * alpha / rest
    dh2 = -h1 * T / rest**2  # d h2 / d alpha
    s1, s2 = tt / alpha, (tt - alpha) / rest  # time into each lobe over its length
    # first lobe: its length is alpha
    q_a = h1 * (d1 / alpha - v1 * s1)
    v_a = -h1 * a1 * s1
    a_a = -h1 * a1 / alpha
    # second lobe: start alpha, length T - alpha, height h2(alpha)
    q_a = q_a - h2 * v2 - h2 * (d2 / rest - v2 * s2) + dh2 * d2
    v_a = v_a - h2 * a2 + h2 * a2 * s2 + dh2 * v2
    a_a = a_a + h2 * a2 / rest + dh2 * a2
    k = -alpha / rest  # d h2 / d h1
    return (q_a, v_a, a_a), (d1 + k * d2, v1 + k * v2, a1 + k * a2)
