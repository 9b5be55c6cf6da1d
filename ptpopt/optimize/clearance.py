r"""The clearance as a constraint of the paper's law, where it binds.

The search of :mod:`.search` does not see collisions: a candidate that comes
closer than the clearance is scaled back by the validator (one factor on all
added laws, bisection), which can give away most of the saving when only one
joint's added law causes the contact. Here, from that scaled-back motion
(which keeps the clearance, not necessarily the margin above it), SLSQP
(:func:`~.active_set.slsqp_polish`) minimises the same energy in the scaled
variables of :mod:`.active_set` ``(alpha / T, h1 / v_lim)`` under the speed
and position limits and

.. math::

    d(q(t_s)) \ge c + \delta \qquad t_s \in \{0, \Delta t, \dots, T\},\;
    d_0(t_s) < c + \delta + b,

with ``d`` the smallest distance between the checker's pairs [m], ``c`` the
clearance (or the checker's own margin, if larger), ``\delta`` =
:data:`SAMPLE_MARGIN` (room for what dips between samples), ``\Delta t`` =
:data:`SAMPLE_DT`, and only at the times where the start's distance ``d_0``
is within ``b`` = :data:`BAND` of the floor. Its Jacobian is taken by
forward differences of the distances (no inverse dynamics involved). The
result goes through the validator's exact checks like every candidate; it is
kept only if it passes them (or its own scale-back from the start does) and
draws less energy.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..collision import distance_gradient
from ..laws.double_trapezoid import double_trapezoid
from ..problem import ALPHA_RANGE
from .active_set import Constraints, ScaledObjective, box_to_scaled, scaled_to_box, slsqp_polish
from .budget import check

SAMPLE_DT = 0.02
"""Step [s] of the times where the distance is constrained (the checker's coarse step)."""

SAMPLE_MARGIN = 2e-3
"""Distance [m] above the clearance kept at the samples, for what dips between them."""

BAND = 0.02
"""Only the sample times where the start's distance is within this [m] of the floor are
constrained (the exact check of the end point sees every instant)."""

JAC_STEP = 1e-5
"""Difference step of the distances: forward, in the scaled variables, in
:func:`clearance_polish`; central, in ``q`` [rad], in :class:`KnotDistances`."""

MAX_ITER = 30
"""SLSQP iterations of the clearance polish."""


@dataclass(frozen=True)
class ClearanceOutcome:
    """What :func:`clearance_polish` found.

    Attributes:
        x: Box coordinates ``(nf, 2)`` of SLSQP's end point.
        nit: SLSQP iterations.
        samples: Times where the distance was constrained (0: none near contact).
        message: SLSQP's message.
    """

    x: np.ndarray
    nit: int
    samples: int
    message: str


class Distances:
    """Smallest pair distance [m] at fixed times, for many parameter sets at once."""

    def __init__(self, run: Any, cons: Constraints) -> None:
        problem = run.problem
        self.problem, self.cons, self.checker = problem, cons, run.checker
        T = problem.duration
        n = max(2, int(np.ceil(T / SAMPLE_DT)) + 1)
        self.t = np.linspace(0.0, T, n)
        q, _, _ = problem.reference.at_time(self.t)
        self.q_ref = np.asarray(q, dtype=float)  # (n, nj)
        self.free = list(problem.free)
        self.evals = 0

    def restrict(self, z: np.ndarray, below: float) -> None:
        """Keep only the sample times where the distance at ``z`` is below ``below`` [m]."""
        keep = self(z[None])[0] < below
        self.t, self.q_ref = self.t[keep], self.q_ref[keep]

    def configurations(self, Z: np.ndarray) -> np.ndarray:
        """Joint positions ``(K, n_samples, n_joints)`` [rad] at the sample times."""
        p = self.problem
        alpha, h1 = self.cons.unscale(np.atleast_2d(Z))
        alpha = np.clip(alpha, ALPHA_RANGE[0] * p.duration, ALPHA_RANGE[1] * p.duration)
        d, _, _ = double_trapezoid(self.t[None, :, None], p.duration, alpha[:, None, :], 1.0,
                                   p.accel_ratio)  # fmt: skip
        Q = np.repeat(self.q_ref[None], len(alpha), axis=0)
        Q[..., self.free] += h1[:, None, :] * d  # (K, n, nj)
        self.evals += len(alpha)
        return Q

    def near(self, Z: np.ndarray) -> np.ndarray:
        """As :meth:`__call__` for ``Z[0]`` and its neighbours ``Z[1:]`` (difference quotients).

        Each sample time's distances come from
        :meth:`~ptpopt.collision.CollisionChecker.min_distance_near`: at the
        neighbours only the pairs that can be the closest there.
        """
        Q = self.configurations(Z)
        if not np.all(np.isfinite(Q)):
            return self._distances(Q)
        return np.asarray(self.checker.min_distance_near(Q[0], Q.transpose(1, 0, 2))).T

    def __call__(self, Z: np.ndarray) -> np.ndarray:
        """Distances ``(K, n_samples)`` for scaled points ``Z`` ``(K, 2 nf)``."""
        return self._distances(self.configurations(Z))

    def _distances(self, Q: np.ndarray) -> np.ndarray:
        out = np.full(Q.shape[:2], -1.0)  # a non-finite point: 1 m deep in contact (finite)
        ok = np.all(np.isfinite(Q), axis=(1, 2))
        if np.any(ok):
            flat = Q[ok].reshape(-1, Q.shape[-1])
            out[ok] = np.asarray(self.checker.min_distance(flat), dtype=float).reshape(
                -1, Q.shape[1]
            )
        return out


def clearance_polish(
    run: Any, obj: Any, x0: np.ndarray, nodes: int, scale: float, maxiter: int = MAX_ITER
) -> ClearanceOutcome:
    """SLSQP on the energy with the clearance at the sample times near contact, from ``x0``.

    Args:
        run: The prepared run (its problem, checker and clearance).
        obj: The :class:`~ptpopt.optimize.search.BatchObjective`.
        x0: Start in box coordinates ``(nf, 2)``: a motion that keeps the
            clearance (not necessarily the margin above it).
        nodes: Gauss-Legendre nodes per piece of the energies.
        scale: Energy scale in [J] (the reference's energy).
        maxiter: SLSQP iteration limit.
    """
    cons = Constraints.of(run.problem)
    dist = Distances(run, cons)
    # the exact check certifies the larger of the clearance and the checker's own margin
    floor = max(run.settings.min_clearance, run.checker.margin) + SAMPLE_MARGIN
    sobj = ScaledObjective(obj, cons, nodes, scale)
    z0 = box_to_scaled(obj, cons, np.asarray(x0, dtype=float)[None])[0]
    dist.restrict(z0, floor + BAND)
    if len(dist.t) == 0:  # nothing near: the start is as good as it gets here
        return ClearanceOutcome(np.asarray(x0, dtype=float), 0, 0, "no sample near contact")

    def clear(z: np.ndarray) -> np.ndarray:
        return dist(z[None])[0] - floor

    def clear_jac(z: np.ndarray) -> np.ndarray:
        Z = np.repeat(z[None], 1 + z.size, axis=0)
        Z[np.arange(1, z.size + 1), np.arange(z.size)] += JAC_STEP
        D = dist.near(Z)
        return ((D[1:] - D[0]) / JAC_STEP).T

    z, nit, message = slsqp_polish(
        sobj, z0, maxiter, None, extra=[{"type": "ineq", "fun": clear, "jac": clear_jac}]
    )
    x = scaled_to_box(obj, cons, z[None])[0]
    return ClearanceOutcome(x, nit, len(dist.t), message)


class KnotDistances:
    """The clearance as a constraint of the piecewise-linear search (:mod:`.piecewise_linear`).

    Smallest pair distance minus the floor at the :data:`SAMPLE_DT` sample
    times, as a function of the search's flat variables ``x`` (joint by joint
    ``z / scale``, knot velocities ``W_f = N z_f``). The positions there are
    affine in ``x``, ``q(t_s) = q_ref(t_s) + A_s x``, so the Jacobian is
    ``d'(q(t_s)) A_s`` with ``d'`` by central differences of
    :meth:`~ptpopt.collision.CollisionChecker.min_distance_near` (``2 n``
    configurations per sample; no inverse dynamics).

    Args:
        problem: The PTP problem.
        joints: Joints that carry a law, in the order of ``x``'s blocks.
        knots: Interior knot times in [s].
        N: Zero-displacement basis ``(K, nz)``.
        scale: Per-joint scale of ``z`` (``x = z / scale``).
        checker: The collision checker.
        floor: Distance [m] the samples keep (clearance plus :data:`SAMPLE_MARGIN`).
    """

    def __init__(
        self,
        problem: Any,
        joints: tuple[int, ...],
        knots: np.ndarray,
        N: np.ndarray,
        scale: np.ndarray,
        checker: Any,
        floor: float,
    ) -> None:
        from ..laws.piecewise_linear import piecewise_linear_basis

        T = problem.duration
        self.t = np.linspace(0.0, T, max(2, int(np.ceil(T / SAMPLE_DT)) + 1))
        q, _, _ = problem.reference.at_time(self.t)
        self.q_ref = np.asarray(q, dtype=float)
        Bd, _, _ = piecewise_linear_basis(self.t, T, knots)
        self.BdN = Bd @ N  # (S, nz)
        self.joints, self.scale = list(joints), np.asarray(scale, dtype=float)
        self.checker, self.floor = checker, float(floor)

    def restrict(self, xs: list[np.ndarray]) -> int:
        """Keep the sample times within :data:`BAND` of the floor on any of ``xs``; how many."""
        d = np.min([self(x) for x in xs], axis=0)
        keep = d < BAND
        self.t, self.q_ref, self.BdN = self.t[keep], self.q_ref[keep], self.BdN[keep]
        return int(keep.sum())

    def positions(self, x: np.ndarray) -> np.ndarray:
        """Joint positions ``(S, n_joints)`` [rad] at the sample times."""
        Z = x.reshape(len(self.joints), -1) * self.scale[:, None]
        Q = self.q_ref.copy()
        Q[:, self.joints] += self.BdN @ Z.T
        return Q

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """Distance above the floor [m] at each sample time (``-1 - floor``: non-finite ``x``)."""
        check()
        Q = self.positions(x)
        if not np.all(np.isfinite(Q)):
            return np.full(len(Q), -1.0 - self.floor)
        return np.asarray(self.checker.min_distance(Q), dtype=float) - self.floor

    def jacobian(self, x: np.ndarray) -> np.ndarray:
        """``d (distance) / d x``, shape ``(S, x.size)``."""
        check()
        Q = self.positions(x)
        if not np.all(np.isfinite(Q)):
            return np.zeros((len(Q), x.size))
        g = distance_gradient(self.checker, Q, JAC_STEP)  # (S, n)
        blocks = [g[:, [k]] * self.BdN * s for k, s in zip(self.joints, self.scale, strict=True)]
        return np.concatenate(blocks, axis=1)
