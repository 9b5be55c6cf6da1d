"""The cell's slack: which moves get longer, and what a waiting arm draws.

Each free move's energy-versus-duration curve is sampled at a few durations
(:data:`FACTORS` times its minimum, plus the uniform override's factor); its
lower convex hull is a piecewise-linear convex function. Giving the slack to
the segments with the lowest marginal energy (J per extra second) first, and
to waiting (at the waypoint whose holding power is lowest) once waiting is
cheaper, is the exact minimum of that separable convex problem; at the
optimum the marginal energies of all lengthened moves are equal up to the
sampling, and at most one move ends between two samples.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..energy import PAPER_MODEL, DriveArrays, EnergyModel, motor_current
from ..model.robot import Robot

FACTORS = (1.0, 1.1, 1.25, 1.5, 2.0)
"""Durations (times the minimum) at which each move's energy is sampled."""


def holding_power(robot: Robot, q: np.ndarray, model: EnergyModel = PAPER_MODEL) -> np.ndarray:
    """Electrical power in [W] to hold each configuration of ``q`` against gravity.

    ``sum_j Ra_j i_j^2`` with ``i = g(q) / (eta kr kt)``: at rest the motors
    only dissipate in their windings. ``q`` is ``(n, n_joints)``.
    """
    drv = DriveArrays.of(robot)
    q = np.atleast_2d(q)
    tau = np.array([robot.gravity_torque(qk) for qk in q])  # (n, n_joints)
    cur = motor_current(tau.T, np.zeros_like(tau.T), drv, model.gearbox)  # (n_joints, n)
    return (drv.resistance[:, None] * cur**2).sum(axis=0)


def lower_hull(t: np.ndarray, e: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The lower convex hull of the points ``(t, e)`` (``t`` sorted), as its vertices."""
    pts: list[tuple[float, float]] = []
    for p in zip(t.tolist(), e.tolist()):
        while len(pts) >= 2:
            (x1, y1), (x2, y2) = pts[-2], pts[-1]
            if (y2 - y1) * (p[0] - x1) >= (p[1] - y1) * (x2 - x1):
                pts.pop()  # pts[-1] lies on or above the chord
            else:
                break
        pts.append(p)
    arr = np.array(pts)
    return arr[:, 0], arr[:, 1]


@dataclass(frozen=True)
class Allocation:
    """Durations of the free moves and where the rest of the slack is waited.

    Attributes:
        durations: ``T`` of each free move in [s].
        wait: Seconds waited in addition to the dwells.
        predicted: The program's predicted energy of moves plus that wait [J].
    """

    durations: np.ndarray
    wait: float
    predicted: float


def allocate(
    curves: list[tuple[np.ndarray, np.ndarray]], slack: float, wait_power: float
) -> Allocation:
    """Spend ``slack`` seconds over the moves' convex curves and waiting.

    Args:
        curves: Per free move, sampled durations (ascending, the first the
            minimum) and energies [J].
        slack: Seconds to spend (>= 0).
        wait_power: Power drawn while waiting [W] (0 with brakes).
    """
    segs = []  # (slope, move, dt)
    starts, base = [], 0.0
    for m, (t, e) in enumerate(curves):
        ht, he = lower_hull(np.asarray(t, float), np.asarray(e, float))
        starts.append(ht[0])
        base += he[0]
        for j in range(len(ht) - 1):
            dt = ht[j + 1] - ht[j]
            segs.append(((he[j + 1] - he[j]) / dt, m, ht[j], ht[j + 1]))
    segs.sort(key=lambda s: (s[0], s[1], s[2]))
    dur = np.array(starts, dtype=float)
    left, energy = float(slack), base
    for slope, m, t0, t1 in segs:
        if left <= 0 or slope >= wait_power:
            break
        take = min(t1 - t0, left)
        dur[m] = t1 if take == t1 - t0 else t0 + take  # a full segment lands on its sample
        left -= take
        energy += slope * take
    return Allocation(dur, max(left, 0.0), energy + wait_power * max(left, 0.0))
