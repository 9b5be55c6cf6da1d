"""The cases on one page: each one's motions sampled, its place on the grid, the camera."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ...exceptions import InvalidInputError
from ...model.robot import Robot
from ...optimize.result import Result
from ..obstacles import obstacle_corners
from .meshes import MESH_BUDGET, Part, robot_parts

_PATH_POINTS = 120  # samples of each end-effector path tube


@dataclass
class Case:
    label: str
    robot: Any
    result: Any
    slug: str
    times: np.ndarray = field(default_factory=lambda: np.zeros(0))
    poses: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)
    paths: dict[str, np.ndarray] = field(default_factory=dict)
    lo: np.ndarray = field(default_factory=lambda: np.zeros(3))
    hi: np.ndarray = field(default_factory=lambda: np.zeros(3))
    offset: np.ndarray = field(default_factory=lambda: np.zeros(3))


def check_case(label: Any, robot: Any, result: Any) -> None:
    if not isinstance(robot, Robot):
        raise InvalidInputError(
            f"case {label!r}: robot must be a ptpopt.Robot, got {type(robot).__name__}"
        )
    if not isinstance(result, Result):
        raise InvalidInputError(
            f"case {label!r}: result must be a ptpopt Result, got {type(result).__name__}"
        )
    if tuple(result.joint_names) != tuple(robot.joint_names):
        raise InvalidInputError(
            f"case {label!r}: the result's joints {list(result.joint_names)} are not the "
            f"robot's {list(robot.joint_names)}"
        )


MOTIONS = (("reference", True), ("optimal", False))
"""The motions drawn per case, and whether each is the ghost."""


def scene_parts(cases: list[Case], meshes: str) -> tuple[dict[int, list[Part]], dict[int, str]]:
    """Geometry per robot (shared between cases of the same robot), within the budget."""
    robots: dict[int, tuple[Any, int]] = {}
    for c in cases:
        r, n = robots.get(id(c.robot), (c.robot, 0))
        robots[id(c.robot)] = (r, n + 2)
    parts_of: dict[int, list[Part]] = {}
    mode_of: dict[int, str] = {}
    total_copies = sum(n for _, n in robots.values())
    for key, (r, n) in robots.items():
        budget = MESH_BUDGET * n / total_copies
        parts_of[key], mode_of[key] = robot_parts(r, meshes, n, budget)
    return parts_of, mode_of


def _link_frames(robot: Any, links: Sequence[str]) -> dict[str, int]:
    import pinocchio as pin

    model = robot.model
    out = {}
    for name in links:
        if not model.existFrame(name):
            continue
        out[name] = (
            model.getFrameId(name, pin.BODY)
            if model.existFrame(name, pin.BODY)
            else model.getFrameId(name)
        )
    return out


def _poses(robot: Any, q: np.ndarray, frames: dict[str, int]) -> dict[str, np.ndarray]:
    """Base-frame poses ``(n_samples, 4, 4)`` of the given frames."""
    import pinocchio as pin

    data = robot.model.createData()
    out = {name: np.empty((len(q), 4, 4)) for name in frames}
    for k, qk in enumerate(q):
        pin.framesForwardKinematics(robot.model, data, np.asarray(qk, dtype=float))
        for name, fid in frames.items():
            out[name][k] = data.oMf[fid].homogeneous
    return out


def quaternions(R: np.ndarray) -> np.ndarray:
    """Quaternions ``[x, y, z, w]`` of rotation matrices, sign-continuous."""
    import pinocchio as pin

    qs = np.array([pin.Quaternion(r).coeffs() for r in R])
    for k in range(1, len(qs)):
        if np.dot(qs[k], qs[k - 1]) < 0:
            qs[k] = -qs[k]
    return qs


def _part_box(p: Part) -> tuple[np.ndarray, np.ndarray]:
    """Corners ``(lo, hi)`` of a part's bounding box in its own frame."""
    if p.vertices is not None:
        return p.vertices.min(axis=0), p.vertices.max(axis=0)
    lo = hi = np.zeros(3)
    if p.kind == "box":
        lo, hi = -np.asarray(p.size) / 2, np.asarray(p.size) / 2
    elif p.kind in ("cylinder", "sphere"):
        rr = max(p.size)
        lo, hi = -np.full(3, rr / 2), np.full(3, rr / 2)
    return lo, hi


def sample_motions(c: Case, parts: list[Part], fps: float, obstacles: tuple = ()) -> None:
    """Poses and paths of one case's motions, and its bounding box (``c.lo``, ``c.hi``).

    The box holds the obstacles too, so that the camera frames them.
    """
    links = sorted({p.link for p in parts} | {c.robot.end_effector})
    frames = _link_frames(c.robot, links)
    c.times = c.result.optimal.sample(1.0 / fps)
    pts = []
    for name, _ in MOTIONS:
        traj = getattr(c.result, name)
        q, _, _ = traj.at_time(c.times)
        c.poses[name] = _poses(c.robot, q, frames)
        tp = np.linspace(0.0, traj.duration, _PATH_POINTS)
        c.paths[name] = c.robot.link_positions(traj.at_time(tp)[0])
        pts.append(c.paths[name])
        pts.extend(P[:, :3, 3] for P in c.poses[name].values())
        for p in parts:  # corners of each part's bounding box, along the motion
            if p.link not in c.poses[name]:
                continue
            lo, hi = _part_box(p)
            corners = np.array(np.meshgrid(*zip(lo, hi, strict=True))).reshape(3, -1).T
            P = c.poses[name][p.link][:: max(1, len(c.times) // 10)] @ p.origin
            pts.append(
                np.einsum("nij,kj->nki", P[:, :3, :3], corners).reshape(-1, 3)
                + np.repeat(P[:, :3, 3], len(corners), axis=0)
            )
    pts.extend(obstacle_corners(o) for o in obstacles)
    allp = np.concatenate(pts)
    c.lo, c.hi = allp.min(axis=0), allp.max(axis=0)


def view_axes(robot: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Camera direction (towards the camera), screen-right and screen-up axes."""
    if robot.plane is not None:
        a, b = robot.plane
        normal = ({0, 1, 2} - {a, b}).pop()
        right = np.eye(3)[a]
        up = np.eye(3)[b]
        toward = np.cross(right, up)
        if normal == 2:  # horizontal plane: look from above, slightly tilted
            return toward + 0.35 * (-up), right, up
        return toward + 0.2 * right + 0.15 * up, right, up
    toward = np.array([1.0, -1.2, 0.7])
    right = np.cross([0.0, 0.0, 1.0], toward)
    right /= np.linalg.norm(right)
    return toward, right, np.array([0.0, 0.0, 1.0])


def layout(cases: list[Case]) -> tuple[int, np.ndarray, np.ndarray]:
    """Place the cases on a grid in the view plane (``c.offset``); columns and scene box."""
    _, right, up = view_axes(cases[0].robot)
    ncol = math.ceil(math.sqrt(len(cases)))
    wid = max(float(np.dot(c.hi - c.lo, np.abs(right))) for c in cases)
    hei = max(float(np.dot(c.hi - c.lo, np.abs(up))) for c in cases)
    gap = 0.25 * max(wid, hei)
    for k, c in enumerate(cases):
        row, col = divmod(k, ncol)
        centre = 0.5 * (c.lo + c.hi)
        c.offset = col * (wid + gap) * right - row * (hei + gap) * up
        c.offset = c.offset - (np.dot(centre, right) * right + np.dot(centre, up) * up)
    lo = np.min([c.lo + c.offset for c in cases], axis=0)
    hi = np.max([c.hi + c.offset for c in cases], axis=0)
    return ncol, lo, hi


def fit_camera(robot: Any, half: np.ndarray) -> dict[str, Any]:
    """The camera that fits the scene's bounding box (vertical fov 40 deg)."""
    toward, right, up = view_axes(robot)
    fov = 40.0
    d = toward / np.linalg.norm(toward)
    radius = float(np.linalg.norm(half))
    aspect_fit = max(np.dot(half, np.abs(right)) / 1.6, np.dot(half, np.abs(up)))
    depth = float(np.dot(half, np.abs(d)))
    dist = 1.25 * max(aspect_fit, 0.4 * radius) / math.tan(math.radians(fov / 2)) + depth
    cam = d * dist
    # leave the top of the view to the legend and the controls: aim above the centre
    shift = 0.05 * 2.0 * dist * math.tan(math.radians(fov / 2)) * up
    cam = cam + shift
    return {  # in the three.js y-up frame of meshcat's camera: (x, z, -y)
        "fov": fov,
        "position": [cam[0], cam[2], -cam[1]],
        "target": [shift[0], shift[2], -shift[1]],
    }


def grid_name(k: int, n: int, ncol: int) -> str:
    if n == 1:
        return ""
    nrow = math.ceil(n / ncol)
    row, col = divmod(k, ncol)
    if nrow == 1:
        vert = ""
    else:
        vert = "top" if row == 0 else "bottom" if row == nrow - 1 else f"row {row + 1}"
    horiz = "left" if col == 0 else "right" if col == ncol - 1 else f"column {col + 1}"
    return f"{vert} {horiz}".strip()
