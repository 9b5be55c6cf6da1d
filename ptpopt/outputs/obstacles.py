"""Static obstacles as the outputs draw them: poses, bounding boxes, plane sections.

The obstacles are :class:`ptpopt.collision.Obstacle` objects (or an obstacle
TOML file, see :func:`ptpopt.collision.load_obstacles`), in the robot's base
frame, in [m] and [rad]. The replay draws them as translucent meshcat
objects; the planar path plot draws their section by the arm's plane.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

CYLINDER_SIDES = 64
"""Sides of the prism that stands for a cylinder in a plane section."""


def _rotation(rpy: Any) -> np.ndarray:
    """Rotation matrix of roll, pitch, yaw in [rad] (``R = Rz(yaw) Ry(pitch) Rx(roll)``)."""
    r, p, y = (float(a) for a in rpy)
    cr, sr, cp, sp, cy, sy = (
        math.cos(r),
        math.sin(r),
        math.cos(p),
        math.sin(p),
        math.cos(y),
        math.sin(y),
    )
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def obstacle_pose(obstacle: Any) -> np.ndarray:
    """The 4x4 pose of an obstacle in the base frame (translation in [m])."""
    T = np.eye(4)
    T[:3, :3] = _rotation(obstacle.rpy)
    T[:3, 3] = obstacle.position
    return T


def _local_vertices(obstacle: Any) -> np.ndarray:
    """Vertices of the obstacle's convex polytope in its own frame (a cylinder: a prism)."""
    if obstacle.shape == "box":
        half = np.asarray(obstacle.size) / 2
        signs = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T
        return signs * half
    r = obstacle.size[0]
    if obstacle.shape == "sphere":  # its bounding box (spheres are cut analytically)
        return np.array(np.meshgrid([-r, r], [-r, r], [-r, r])).reshape(3, -1).T
    half = obstacle.size[1] / 2
    a = np.linspace(0.0, 2 * math.pi, CYLINDER_SIDES, endpoint=False)
    # the circumscribed prism, so that the drawn section never falls inside the cylinder's
    rr = r / math.cos(math.pi / CYLINDER_SIDES)
    ring = np.column_stack([rr * np.cos(a), rr * np.sin(a)])
    return np.vstack([np.column_stack([ring, np.full(len(a), z)]) for z in (-half, half)])


def obstacle_corners(obstacle: Any) -> np.ndarray:
    """Points in the base frame [m] whose bounding box holds the obstacle."""
    T = obstacle_pose(obstacle)
    return _local_vertices(obstacle) @ T[:3, :3].T + T[:3, 3]


def _hull_2d(points: np.ndarray) -> np.ndarray:
    """Convex hull of 2-D points, counter-clockwise (Andrew's monotone chain)."""
    pts = sorted({(round(float(x), 12), round(float(y), 12)) for x, y in points})
    if len(pts) < 3:
        return np.array(pts, dtype=float).reshape(-1, 2)

    def cross(o: tuple[float, float], a: tuple[float, float], b: tuple[float, float]) -> float:
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list[tuple[float, float]] = []
    upper: list[tuple[float, float]] = []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 1e-12:
            lower.pop()
        lower.append(p)
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 1e-12:
            upper.pop()
        upper.append(p)
    return np.array(lower[:-1] + upper[:-1], dtype=float)


def plane_section(obstacle: Any, plane: tuple[int, int], offset: float) -> Any:
    """The obstacle cut by the plane ``{x[n] = offset}`` spanned by base axes ``plane``.

    Args:
        obstacle: A :class:`ptpopt.collision.Obstacle`.
        plane: The two base-frame axes of the plane, e.g. ``(0, 2)`` for x-z.
        offset: The plane's coordinate along the third axis, in [m].

    Returns:
        ``("circle", (u, v), radius)`` for a sphere, ``("polygon", (k, 2)
        array)`` for a box or cylinder (counter-clockwise, in plane
        coordinates [m]; a cylinder is its circumscribed 64-sided prism), or
        ``None`` when the plane misses the obstacle.
    """
    a, b = plane
    n = ({0, 1, 2} - {a, b}).pop()
    if obstacle.shape == "sphere":
        d = offset - obstacle.position[n]
        r = obstacle.size[0]
        if abs(d) >= r:
            return None
        return ("circle", (obstacle.position[a], obstacle.position[b]), math.sqrt(r * r - d * d))
    V = obstacle_corners(obstacle)
    s = V[:, n] - offset
    pts = [V[k] for k in np.flatnonzero(np.abs(s) < 1e-12)]
    neg, pos = np.flatnonzero(s < -1e-12), np.flatnonzero(s > 1e-12)
    for i in neg:  # the section of a convex hull: its vertex pairs across the plane
        w = s[i] / (s[i] - s[pos])
        pts.extend(V[i] + w[:, None] * (V[pos] - V[i]))
    if len(pts) < 3:
        return None
    hull = _hull_2d(np.array(pts)[:, [a, b]])
    return ("polygon", hull) if len(hull) >= 3 else None
