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
:data:`~ptpopt.collision.clearance.SAMPLE_MARGIN` (room for what dips between
samples), ``\Delta t`` = :data:`~ptpopt.collision.clearance.SAMPLE_DT`, and only
at the times where the start's distance ``d_0`` is within ``b`` =
:data:`~ptpopt.collision.clearance.BAND` of the floor. Its Jacobian is taken by
forward differences of the distances (no inverse dynamics involved). The
result goes through the validator's exact checks like every candidate; it is
kept only if it passes them (or its own scale-back from the start does) and
draws less energy.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ...collision.clearance import BAND, JAC_STEP, SAMPLE_DT, SAMPLE_MARGIN
from ...laws.double_trapezoid import double_trapezoid
from ...problem import ALPHA_RANGE
from .active_set import Constraints, ScaledObjective, box_to_scaled, scaled_to_box, slsqp_polish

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
        obj: The :class:`~ptpopt.optimize.double_trapezoid.search.BatchObjective`.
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
