"""The clearance as a constraint of the search: distances at sample times, and their Jacobian."""

from __future__ import annotations

from typing import Any

import numpy as np

from ...collision.clearance import BAND, JAC_STEP, SAMPLE_DT, distance_gradient
from ...laws.piecewise_linear import piecewise_linear_basis
from ..budget import check


class KnotDistances:
    """The clearance as a constraint of the piecewise-linear search (:mod:`.slsqp`).

    Smallest pair distance minus the floor at the
    :data:`~ptpopt.collision.clearance.SAMPLE_DT` sample times, as a function
    of the search's flat variables ``x`` (joint by joint ``z / scale``, knot
    velocities ``W_f = N z_f``). The positions there are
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
        floor: Distance [m] the samples keep (clearance plus
            :data:`~ptpopt.collision.clearance.SAMPLE_MARGIN`).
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
        T = problem.duration
        self.t = np.linspace(0.0, T, max(2, int(np.ceil(T / SAMPLE_DT)) + 1))
        q, _, _ = problem.reference.at_time(self.t)
        self.q_ref = np.asarray(q, dtype=float)
        Bd, _, _ = piecewise_linear_basis(self.t, T, knots)
        self.BdN = Bd @ N  # (S, nz)
        self.joints, self.scale = list(joints), np.asarray(scale, dtype=float)
        self.checker, self.floor = checker, float(floor)

    def restrict(self, xs: list[np.ndarray]) -> int:
        """Keep the sample times within :data:`~ptpopt.collision.clearance.BAND` of the floor on
        any of ``xs``; how many."""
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
