"""The search's linear constraints: speed and acceleration limits at the knots, positions."""

from __future__ import annotations

import numpy as np

from ...laws import Trajectory
from ...laws.piecewise_linear import piecewise_linear_basis
from ...problem import SPEED_MARGIN, PTPProblem, velocity_zeros

POSITION_SAMPLES = 4
"""Times per piece at which the position limits are imposed during the search."""


POSITION_ROUNDS = 3
"""Searches again with the position limits imposed (see :func:`extreme_times`)."""


POSITION_MARGIN = 1e-6
"""Room [rad or m] kept from a position limit where it is imposed: where the last
solution's peaks move by a little, the next one's stay inside (ur5 move 48 of
``dev/bench/bench_arms.py``: 3e-5 rad past the elbow's limit after one round without
it, 3e-8 after two)."""


def extreme_times(traj: Trajectory) -> np.ndarray:
    """Where any joint's position can peak: the breakpoints and the velocity's zeros [s].

    The positions are piecewise quadratic, so these are the times
    :meth:`~ptpopt.problem.PTPProblem.violations` checks. Imposed at the last
    solution's peaks, the limits hold at the next one's up to how far its
    peaks move; on ``dev/bench/bench_arms.py``'s ur5 moves 22 and 48 a grid of
    :data:`POSITION_SAMPLES` times per piece alone left the elbow 8e-5 rad
    past its limit between samples, and the scale-back towards the
    double-trapezoid optimum (on that limit) then kept 1-2 % of the way.
    """
    tb, _, tz, cross = velocity_zeros(traj)
    return np.union1d(tb, tz[cross])


def linear_constraints(
    problem: PTPProblem,
    joints: tuple[int, ...],
    knots: np.ndarray,
    N: np.ndarray,
    scale: np.ndarray,
    positions: bool = True,
    times: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """``G x <= h`` for the flat search variables ``x`` (all joints' ``z / scale``).

    Speed limits at every interior knot (exact), acceleration limits on
    every piece (exact: the added law's acceleration on a piece is the
    difference of its knot velocities over the piece's length, the
    reference's is constant there), and with ``positions`` the position
    limits at :data:`POSITION_SAMPLES` times per piece and at ``times`` [s]
    (see :func:`extreme_times`), only where they can bind.

    Returns:
        ``(G, h)``.
    """
    robot, T = problem.robot, problem.duration
    K = knots.size
    nz = N.shape[1]
    rows, rhs = [], []
    _, v_ref, _ = problem.reference.at_time(knots)
    tau = np.concatenate([[0.0], knots, [T]])
    frac = (np.arange(POSITION_SAMPLES) + 0.5) / POSITION_SAMPLES
    ts = np.concatenate([tau, (tau[:-1, None] + np.diff(tau)[:, None] * frac).ravel()])
    ts = np.unique(np.concatenate([ts, [] if times is None else np.ravel(times)]))
    q_ref, _, _ = problem.reference.at_time(ts)
    Bd, _, _ = piecewise_linear_basis(ts, T, knots)
    BdN = Bd @ N  # (S, nz)
    alim = robot.acceleration_limit
    if alim is not None:
        cuts = np.union1d(tau, problem.reference.breakpoints)
        mid = 0.5 * (cuts[1:] + cuts[:-1])
        _, _, a_ref = problem.reference.at_time(mid)
        BaN = piecewise_linear_basis(mid, T, knots)[2] @ N  # (pieces, nz)
    for f, k in enumerate(joints):
        vlim = robot.velocity_limit[k] * (1 - SPEED_MARGIN)
        hi = np.maximum(vlim - v_ref[:, k], 0.0)  # the reference itself is always allowed
        lo = np.minimum(-vlim - v_ref[:, k], 0.0)
        block = np.zeros((K, nz * len(joints)))
        block[:, f * nz : (f + 1) * nz] = N * scale[f]
        rows += [block, -block]
        rhs += [hi, -lo]
        if alim is not None and np.isfinite(alim[k]):
            amax = alim[k] * (1 - SPEED_MARGIN)
            blk = np.zeros((len(mid), nz * len(joints)))
            blk[:, f * nz : (f + 1) * nz] = BaN * scale[f]
            rows += [blk, -blk]
            rhs += [np.maximum(amax - a_ref[:, k], 0.0), -np.minimum(-amax - a_ref[:, k], 0.0)]
        if not positions:
            continue
        # position: q_ref + Bd N z within limits; |Bd N z| <= sum|Bd| max|w|
        reach = np.abs(Bd).sum(axis=1) * (robot.velocity_limit[k] + np.abs(v_ref[:, k]).max())
        lo_q, hi_q = robot.lower[k], robot.upper[k]
        span = 1e-9 * max(1.0, abs(hi_q - lo_q) if np.isfinite(hi_q - lo_q) else 1.0)
        for sign, bound in ((1.0, hi_q - span), (-1.0, -(lo_q + span))):
            val = sign * q_ref[:, k]
            need = val + reach > bound - POSITION_MARGIN
            if np.any(need):
                blk = np.zeros((int(need.sum()), nz * len(joints)))
                blk[:, f * nz : (f + 1) * nz] = sign * BdN[need] * scale[f]
                rows.append(blk)
                # the margin, where the reference keeps it (else the reference's own room)
                room = bound - val[need]
                rhs.append(np.maximum(room - POSITION_MARGIN, np.minimum(room, 0.0)))
    return np.concatenate(rows), np.concatenate(rhs)
