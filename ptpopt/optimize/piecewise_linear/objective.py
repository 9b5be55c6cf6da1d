"""The search's objective: the energy of many knot-velocity sets at once, and its gradient."""

from __future__ import annotations

import numpy as np
from numpy.polynomial import legendre as L

from ...energy import DEFAULT_NODES, PAPER_MODEL, DriveArrays, EnergyModel, piecewise_energy
from ...energy.gradient import differentiable, node_sensitivities
from ...energy.quadrature import quadrature
from ...laws.piecewise_linear import piecewise_linear_basis
from ...model.robot import Robot
from ...problem import PTPProblem
from ..double_trapezoid.search import penalised

_Tables = tuple[np.ndarray, tuple[np.ndarray, ...], tuple[np.ndarray, ...]]
"""Node times ``(P, m)``, reference ``(q, v, a)`` there, hat basis there."""


class KnotObjective:
    """Energy of many knot-velocity sets at once, on one fixed knot grid.

    Args:
        problem: The PTP problem.
        joints: Indices of the joints that carry an added law.
        knots: Interior knot times in [s], shape ``(K,)``.
        penalty: Penalise drive-limit excess (as :class:`ptpopt.optimize.BatchObjective`).
        model: The :class:`~ptpopt.energy.EnergyModel` whose drawn energy is minimised.

    Call with ``W`` of shape ``(B, len(joints), K)`` knot velocities in
    [rad/s]; returns ``(B,)`` energies in [J]. The reference and the hat
    basis are tabulated once at the quadrature nodes, so one call costs one
    batched RNEA and a few matrix products.
    """

    def __init__(
        self,
        problem: PTPProblem,
        joints: tuple[int, ...],
        knots: np.ndarray,
        penalty: bool = False,
        model: EnergyModel = PAPER_MODEL,
    ) -> None:
        self.problem = problem
        self.model = model
        self.joints = joints
        self.knots = knots
        self.T = problem.duration
        self.edges = np.concatenate([[0.0], knots, [self.T]])
        self.drives = DriveArrays.of(problem.robot)
        self.penalty = penalty
        self.e_ref = 1.0
        self.nfev = 0
        self._cache: dict[int, _Tables] = {}

    def _tables(self, nodes: int) -> _Tables:
        if nodes not in self._cache:
            x, _ = L.leggauss(nodes)
            lo, hi = self.edges[:-1], self.edges[1:]
            t = 0.5 * (lo + hi)[:, None] + 0.5 * (hi - lo)[:, None] * x  # (P, m)
            ref = self.problem.reference.at_time(t.ravel())
            ref = tuple(r.reshape(t.shape + (-1,)) for r in ref)
            self._cache[nodes] = (t, ref, piecewise_linear_basis(t, self.T, self.knots))
        return self._cache[nodes]

    def evaluate(
        self, W: np.ndarray, nodes: int = DEFAULT_NODES, peaks: bool = False
    ) -> dict[str, np.ndarray]:
        """Per-joint energy arrays (see :func:`ptpopt.energy.piecewise_energy`)."""
        W = np.asarray(W, dtype=float)
        B = W.shape[0]
        t_nodes, ref, basis = self._tables(nodes)
        cols = list(self.joints)
        T, knots, reference = self.T, self.knots, self.problem.reference

        def state(t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
            same = t.shape[1:] == t_nodes.shape and np.array_equal(t[0], t_nodes)
            if same and np.all(t == t[:1]):
                out = []
                for r, M in zip(ref, basis, strict=True):
                    added = np.einsum("pmk,bfk->bpmf", M, W)
                    full = np.broadcast_to(r, (B,) + r.shape).copy()
                    full[..., cols] += added
                    out.append(full)
                return out[0], out[1], out[2]
            # generic times (e.g. the end points for the inductive jumps)
            rq = reference.at_time(t.ravel())
            Ms = piecewise_linear_basis(t, T, knots)
            out = []
            for r, M in zip(rq, Ms, strict=True):
                full = r.reshape(t.shape + (-1,)).copy()
                full[..., cols] += np.einsum("b...k,bfk->b...f", M, W)
                out.append(full)
            return out[0], out[1], out[2]

        edges = np.broadcast_to(self.edges, (B, self.edges.size))
        self.nfev += B
        return piecewise_energy(
            self.problem.robot, edges, state, nodes=nodes, peaks=peaks, drives=self.drives,
            model=self.model, compiled_rnea=True,
        )  # fmt: skip

    def __call__(self, W: np.ndarray, nodes: int = DEFAULT_NODES) -> np.ndarray:
        """Total energy in [J] of each candidate, shape ``(B,)`` (penalised if asked)."""
        res = self.evaluate(W, nodes, peaks=self.penalty)
        if self.penalty:
            return penalised(self.problem.robot, res, res["drawn"], self.e_ref)
        return res["drawn"]

    def gradient(self, W: np.ndarray, nodes: int = DEFAULT_NODES) -> np.ndarray | None:
        """``d E / d W`` [J s/rad] of one knot-velocity set ``W`` ``(len(joints), K)``.

        The derivative of :meth:`__call__`'s function, from one motion:
        :func:`ptpopt.energy.gradient.node_sensitivities` at the nodes, pulled
        back through the RNEA by its exact vector-Jacobian product
        (:meth:`~ptpopt.model.robot.Robot.rnea_vjp`; an arm with a joint
        that is not revolute takes the torque's Jacobian by differences of
        the batched RNEA: central in ``q``; in ``qdot`` central, exact for the
        quadratic; in ``qddot`` one-sided, exact for the linear), and the hat basis.
        ``None`` where that does not apply: a drive with an inductance, or a
        drive-limit penalty that is active at ``W`` (the caller then takes
        finite differences).
        """
        if not differentiable(self.drives):
            return None
        W = np.asarray(W, dtype=float)
        if self.penalty:
            res = self.evaluate(W[None], nodes, peaks=True)
            if penalised(self.problem.robot, res, res["drawn"], self.e_ref)[0] > res["drawn"][0]:
                return None
        _, ref, basis = self._tables(nodes)
        cols = list(self.joints)
        q, v, a = (r.copy() for r in ref)  # (P, m, nj) each
        for x, M in zip((q, v, a), basis, strict=True):
            x[..., cols] += np.einsum("pmk,fk->pmf", M, W)
        robot = self.problem.robot
        half = 0.5 * np.diff(self.edges)[None]  # (1, P)
        if robot.has_rnea_vjp:  # the exact vector-Jacobian product: one pass per node
            shape, nj = q.shape, q.shape[-1]
            rows = [x.reshape(-1, nj) for x in (q, v, a)]
            tau = robot.torques(*rows).reshape(shape)
            d_tau, d_vel = self._node_sensitivities(tau, v, half, nodes)
            _, gq, gv, ga = robot.rnea_vjp(*rows, d_tau.reshape(-1, nj))
            G = (gq.reshape(shape), gv.reshape(shape) + d_vel, ga.reshape(shape))
            grad = np.zeros((len(cols), self.knots.size))
            for g, M in zip(G, basis, strict=True):
                grad += np.einsum("pmf,pmk->fk", g[..., cols], M)
            return grad
        tau, jac = _torque_jacobian(robot, q, v, a, cols)
        d_tau, d_vel = self._node_sensitivities(tau, v, half, nodes)
        grad = np.zeros((len(cols), self.knots.size))
        for J, M, extra in zip(jac, basis, (None, d_vel[..., cols], None), strict=True):
            G = np.einsum("pmj,pmjf->pmf", d_tau, J)
            if extra is not None:
                G = G + extra
            grad += np.einsum("pmf,pmk->fk", G, M)
        return grad

    def _node_sensitivities(
        self, tau: np.ndarray, v: np.ndarray, half: np.ndarray, nodes: int
    ) -> tuple[np.ndarray, np.ndarray]:
        """``dE/dtau`` and ``dE/dqdot`` at the nodes, ``(P, m, nj)`` each, of one motion."""
        _, d_tau, d_vel = node_sensitivities(
            tau.transpose(0, 2, 1)[None], v.transpose(0, 2, 1)[None], half,
            quadrature(nodes), self.drives, self.model,
        )  # fmt: skip
        return d_tau[0].transpose(0, 2, 1), d_vel[0].transpose(0, 2, 1)


JAC_STEP_Q = 1e-6
"""Step [rad] of the central differences of the torque in ``q``."""


def _torque_jacobian(
    robot: Robot, q: np.ndarray, v: np.ndarray, a: np.ndarray, cols: list[int]
) -> tuple[np.ndarray, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Torque ``(..., nj)`` and its Jacobians ``(..., nj, len(cols))`` in ``q``, ``v``, ``a``.

    One batched RNEA call for the state and its ``5 len(cols)`` perturbations.
    The torque is quadratic in ``v`` and linear in ``a``, so those differences
    are exact up to rounding; the step in ``v`` is 1 rad/s, in ``a`` 1 rad/s^2.
    """
    shape, nj, nf = q.shape, q.shape[-1], len(cols)
    S = int(np.prod(shape[:-1]))
    Q0, V0, A0 = (x.reshape(S, nj) for x in (q, v, a))
    steps = ((0, JAC_STEP_Q), (0, -JAC_STEP_Q), (1, 1.0), (1, -1.0), (2, 1.0))
    batch = [np.stack([Q0, V0, A0])]
    for which, h in steps:
        for f in cols:
            x = np.stack([Q0, V0, A0])
            x[which, :, f] += h
            batch.append(x)
    X = np.concatenate(batch, axis=1)  # (3, (1 + 5 nf) S, nj)
    tau = robot.rnea_columns(X[0].T, X[1].T, X[2].T).T.reshape(1 + 5 * nf, S, nj)
    t0, blocks = tau[0], tau[1:].reshape(5, nf, S, nj)
    jq = (blocks[0] - blocks[1]) / (2 * JAC_STEP_Q)
    jv = (blocks[2] - blocks[3]) / 2.0
    ja = blocks[4] - t0
    jac = tuple(j.transpose(1, 2, 0).reshape(shape + (nf,)) for j in (jq, jv, ja))
    return t0.reshape(shape), jac  # type: ignore[return-value]
