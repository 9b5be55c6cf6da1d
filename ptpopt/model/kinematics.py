"""Closed-form inverse kinematics of planar 2R arms (Cartesian PTP tasks).

Points are given in the arm's plane, in [m]: the first and second base-frame
axes of :attr:`Robot.plane` (for ``robots/planar_2r.urdf``: base x and z,
the paper's x and y). ``elbow`` picks one of the two solutions:

* ``"righty"`` (alias ``"down"``): the elbow lies to the right of the line
  from the shoulder to the tip, seen with the plane's axes as x right and y
  up; the relative elbow angle is positive (counter-clockwise);
* ``"lefty"`` (alias ``"up"``): the mirror solution.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ..exceptions import InfeasibleMotion, InvalidInputError, JointLimitViolation
from .robot import Robot

ELBOWS = {"righty": 1.0, "down": 1.0, "lefty": -1.0, "up": -1.0}
"""Accepted elbow names and the sign of the relative elbow angle."""


def _plane_point(robot: Robot, q: np.ndarray, link: str) -> np.ndarray:
    assert robot.plane is not None
    p = robot.link_positions(q, link)
    return np.array([p[robot.plane[0]], p[robot.plane[1]]])


def planar_ik(robot: Robot, point: Sequence[float], elbow: str = "righty") -> np.ndarray:
    """Joint positions that put the end effector at ``point`` in the plane.

    Args:
        robot: A planar arm with two revolute joints (``robot.plane`` set).
        point: ``(x, y)`` in the arm's plane in [m].
        elbow: ``"righty"``/``"down"`` or ``"lefty"``/``"up"``.

    Returns:
        ``q`` in [rad], shape ``(2,)``, wrapped to ``(-pi, pi]``.

    Raises:
        InvalidInputError: Not a planar 2R arm, bad point or elbow name.
        InfeasibleMotion: The point is out of reach.
        JointLimitViolation: The solution is outside the joint limits.
    """
    if robot.plane is None or robot.n_joints != 2:
        raise InvalidInputError(
            f"Cartesian tasks need a planar arm with 2 revolute joints; {robot.name!r} "
            f"has {robot.n_joints} joints{'' if robot.plane else ' and is not planar'}"
        )
    if elbow not in ELBOWS:
        raise InvalidInputError(f"elbow must be one of {', '.join(ELBOWS)}, got {elbow!r}")
    w = np.asarray(point, dtype=float)
    if w.shape != (2,) or not np.all(np.isfinite(w)):
        raise InvalidInputError(f"a planar point is 2 finite numbers (x, y) in m, got {point!r}")
    model = robot.model
    j1, j2 = (model.getJointId(n) for n in robot.joint_names)
    link1 = model.frames[model.getFrameId(_child_frame(robot, j1))].name
    link2 = model.frames[model.getFrameId(_child_frame(robot, j2))].name
    zero = np.zeros(2)
    base = _plane_point(robot, zero, link1)
    elbow_pt = _plane_point(robot, zero, link2)
    tip = _plane_point(robot, zero, robot.end_effector)
    u1, u2 = elbow_pt - base, tip - elbow_pt
    l1, l2 = float(np.hypot(*u1)), float(np.hypot(*u2))
    if l1 == 0 or l2 == 0:
        raise InvalidInputError("degenerate 2R arm: a link has zero length in the plane")
    phi1 = math.atan2(u1[1], u1[0])
    phi2 = math.atan2(u2[1], u2[0]) - phi1
    # rotation sense of each joint in the plane, from forward kinematics
    eps = 1e-3
    s1 = _sense(_plane_point(robot, np.array([eps, 0.0]), robot.end_effector) - base, tip - base)
    s2 = _sense(
        _plane_point(robot, np.array([0.0, eps]), robot.end_effector) - elbow_pt, tip - elbow_pt
    )
    target = w - base
    r2 = float(target @ target)
    c2 = (r2 - l1**2 - l2**2) / (2 * l1 * l2)
    if abs(c2) > 1 + 1e-12:
        raise InfeasibleMotion(
            f"point ({w[0]:g}, {w[1]:g}) m is out of reach: its distance from the shoulder, "
            f"{math.sqrt(r2):.6g} m, is outside [{abs(l1 - l2):.6g}, {l1 + l2:.6g}] m"
        )
    th2 = ELBOWS[elbow] * math.acos(max(-1.0, min(1.0, c2)))
    th1 = math.atan2(target[1], target[0]) - math.atan2(l2 * math.sin(th2), l1 + l2 * math.cos(th2))
    q = np.array([(th1 - phi1) / s1, (th2 - phi2) / s2])
    q = (q + math.pi) % (2 * math.pi) - math.pi
    reached = _plane_point(robot, q, robot.end_effector)
    if np.linalg.norm(reached - w) > 1e-9 * max(1.0, l1 + l2):  # pragma: no cover - safety net
        raise InfeasibleMotion(f"inverse kinematics failed to reach ({w[0]:g}, {w[1]:g})")
    for k, name in enumerate(robot.joint_names):
        if not robot.lower[k] <= q[k] <= robot.upper[k]:
            raise JointLimitViolation(
                name,
                q[k],
                robot.lower[k],
                robot.upper[k],
                f"IK of ({w[0]:g}, {w[1]:g}) with elbow {elbow}",
            )
    return q


def _child_frame(robot: Robot, joint_id: int) -> str:
    """Name of the body frame attached to a joint (its child link)."""
    for frame in robot.model.frames:
        if frame.parentJoint == joint_id and frame.type.name == "BODY":
            return str(frame.name)
    raise InvalidInputError(f"joint {robot.model.names[joint_id]!r} has no child link")


def _sense(moved: np.ndarray, rest: np.ndarray) -> float:
    """+1 if ``moved`` is ``rest`` turned counter-clockwise, else -1."""
    cross = rest[0] * moved[1] - rest[1] * moved[0]
    return 1.0 if cross > 0 else -1.0
