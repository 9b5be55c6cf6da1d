"""The clearance a motion keeps: its default, the checker ``optimize`` asks for, the check.

Also the gradient of the distance to collision that the searches constrain, and
how they sample it as a constraint (:data:`SAMPLE_DT`, :data:`SAMPLE_MARGIN`,
:data:`BAND`, :data:`JAC_STEP`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from ..exceptions import InvalidInputError
from ..model.robot import Robot
from .checker import CollisionChecker

if TYPE_CHECKING:
    from ..laws import Trajectory

DEFAULT_CLEARANCE = 1e-3
"""Clearance in [m] a successful motion keeps when ``min_clearance`` is not given.

A motion passes the collision check only when its distance to collision is
*greater* than the clearance at every instant (certified between samples by
:meth:`ptpopt.collision.CollisionChecker.check_trajectory`'s bound); 1 mm by
default, so that a returned motion never touches. ``min_clearance=0``
given explicitly still means no contact (distance > 0)."""


SAMPLE_DT = 0.02
"""Step [s] of the times where the distance is constrained (the checker's coarse step)."""

SAMPLE_MARGIN = 2e-3
"""Distance [m] above the clearance kept at the samples, for what dips between them."""

BAND = 0.02
"""Only the sample times where the start's distance is within this [m] of the floor are
constrained (the exact check of the end point sees every instant)."""

JAC_STEP = 1e-5
"""Difference step of the distances: forward, in the scaled variables, in
:func:`ptpopt.optimize.double_trapezoid.clearance.clearance_polish`; central, in ``q`` [rad], in
:class:`ptpopt.optimize.piecewise_linear.clearance.KnotDistances`."""


def collision_checker(robot: Robot, collision: Any, obstacles: Any) -> Any:
    """The collision checker that ``optimize(collision=..., obstacles=...)`` asks for.

    Args:
        robot: The robot.
        collision: ``True`` (build one), ``False``/``None`` (no check), or a
            :class:`ptpopt.collision.CollisionChecker` to use as it is.
        obstacles: Obstacles for a checker built here (TOML path or sequence).

    Returns:
        The checker, or ``None`` when collision checking is off.

    Raises:
        InvalidInputError: Obstacles given with checking off, or given both
            to a ready checker and here.
    """
    if collision is False or collision is None:
        if obstacles is not None:
            raise InvalidInputError("obstacles given but collision checking is off")
        return None
    if isinstance(collision, CollisionChecker):
        if obstacles is not None:
            raise InvalidInputError("give obstacles to the CollisionChecker, not to optimize")
        return collision
    return CollisionChecker.for_robot(robot, obstacles)


def clearance_issue(checker: Any, traj: Trajectory, clearance: float) -> tuple[str, float]:
    """Whether ``traj`` keeps more than ``clearance`` [m] at every instant.

    Returns:
        ``(issue, min_distance)``: ``issue`` is ``""`` when the check's bound
        certifies the clearance, else what failed (pair, distance, time);
        ``min_distance`` is the smallest sampled distance [m].
    """
    check = checker.check_trajectory(traj, margin=max(clearance, checker.margin))
    return ("" if check.collision_free else check.describe()), check.min_distance


def distance_gradient(checker: Any, q: np.ndarray, step: float) -> np.ndarray:
    """``d min_distance / d q`` by central differences of ``checker.min_distance_near``.

    Args:
        checker: A :class:`CollisionChecker` (or anything with its
            ``min_distance_near``).
        q: Joint positions in [rad], ``(K, n_joints)``, finite.
        step: Difference step in [rad].

    Returns:
        ``(K, n_joints)`` in [m/rad] (where the closest pair changes between
        the two sides, the average of both sides' slopes).
    """
    q = np.asarray(q, dtype=float)
    n = q.shape[1]
    steps = np.eye(n) * step
    D = np.asarray(checker.min_distance_near(q, q[:, None, :] + np.concatenate([steps, -steps])))
    return (D[:, :n] - D[:, n:]) / (2 * step)
