"""A mesh's motion: node positions and speeds, interval accelerations (a C1 quadratic spline)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np


@dataclass
class Solution:
    """IPOPT's solution on one mesh (node values, interval accelerations)."""

    t: np.ndarray
    q: np.ndarray  # (N+1, n)
    v: np.ndarray  # (N+1, n)
    a: np.ndarray  # (N, n)
    energy_nlp: float
    status: str
    success: bool
    iterations: int
    clear_nodes: tuple[int, ...] = ()  # mesh nodes where the collision distance was constrained
    evaluations: int = 0  # IPOPT's objective evaluations, all solves of the mesh

    @property
    def constrained(self) -> int:
        """How many mesh nodes had the collision distance as a constraint."""
        return len(self.clear_nodes)


def spline_at(
    tn: np.ndarray, q: np.ndarray, v: np.ndarray, a: np.ndarray, t: Any
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(q, v, a)`` of the C1 piecewise-quadratic spline with node values ``q, v``."""
    t = np.clip(np.asarray(t, dtype=float), tn[0], tn[-1])
    k = np.clip(np.searchsorted(tn, t, side="right") - 1, 0, len(tn) - 2)
    s = (t - tn[k])[..., None]
    ak = a[k]
    return q[k] + v[k] * s + 0.5 * ak * s**2, v[k] + ak * s, ak
