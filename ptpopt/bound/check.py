"""The bound's independent energy check, and its mesh."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..energy import DriveArrays, motor_power_columns
from ..exceptions import InvalidInputError
from ..model.robot import Robot

CHECK_SAMPLES = 20001
"""Samples of the independent fine-grid energy check."""


def mesh_nodes(T: float, Ta: float, n: int) -> np.ndarray:
    """Mesh nodes on ``[0, T]`` with ``Ta`` and ``T - Ta`` among them."""
    lengths = np.array([Ta, T - 2 * Ta, Ta])
    keep = lengths > 1e-12 * T
    lengths = lengths[keep]
    counts = np.maximum(1, np.round(n * lengths / T).astype(int))
    counts[np.argmax(lengths)] += n - counts.sum()
    if np.any(counts < 1):
        raise InvalidInputError(f"nodes={n} is too few for this mesh")
    edges = np.concatenate([[0.0], np.cumsum(lengths)])
    edges[-1] = T
    parts = [np.linspace(edges[i], edges[i + 1], c + 1)[:-1] for i, c in enumerate(counts)]
    return np.concatenate(parts + [[T]])


def fine_grid_energy(
    robot: Robot,
    state: Any,
    duration: float,
    samples: int = CHECK_SAMPLES,
    breakpoints: Any = None,
) -> np.ndarray:
    """Energy per joint by the trapezoid rule on a fine grid.

    An independent check of an energy: ``robot.inverse_dynamics`` at every
    sample, ``max(P, 0)``, the trapezoid rule. With ``breakpoints`` (times
    where the acceleration jumps) each piece between them gets its own
    uniform grid, sampled a hair (``1e-12 T``) inside its ends, so the jumps
    cost no accuracy; without them the grid is uniform over ``[0, T]``.

    Args:
        robot: The robot.
        state: ``state(t) -> (q, v, a)`` for times of shape ``(m,)``.
        duration: ``T`` in [s].
        samples: Grid points in total (about).
        breakpoints: Optional times in [s] where the acceleration jumps.

    Returns:
        ``∫ max(P_j, 0) dt`` per joint in [J], shape ``(n_joints,)``.
    """
    edges = np.array([0.0, duration])
    if breakpoints is not None:
        edges = np.unique(np.clip(np.concatenate([edges, np.ravel(breakpoints)]), 0, duration))
        edges = edges[np.concatenate([[True], np.diff(edges) > 1e-12 * duration])]
        edges[-1] = duration
    lengths = np.diff(edges)
    counts = np.maximum(3, np.round(samples * lengths / duration).astype(int))
    eps = 1e-12 * duration
    ts, ws = [], []
    for lo, hi, m in zip(edges[:-1], edges[1:], counts, strict=True):
        t = np.linspace(lo, hi, m)
        w = np.full(m, (hi - lo) / (m - 1))
        w[[0, -1]] *= 0.5
        t[0], t[-1] = lo + eps, hi - eps
        ts.append(t)
        ws.append(w)
    t, w = np.concatenate(ts), np.concatenate(ws)
    q, v, a = state(t)
    tau = robot.rnea_columns(np.asarray(q).T, np.asarray(v).T, np.asarray(a).T).T
    p = np.maximum(motor_power_columns(tau, np.asarray(v), DriveArrays.of(robot)), 0.0)
    return w @ p
