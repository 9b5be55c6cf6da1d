"""The scene as meshcat commands: the robots, their animation, the paths and the obstacles.

A small in-process recorder builds meshcat's own commands and packs each with
msgpack exactly as meshcat's ZMQ bridge does; no meshcat server is started.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..naming import case_slug
from ..obstacles import obstacle_pose
from .cases import MOTIONS, Case, quaternions
from .meshes import Part

REFERENCE_COLOR = 0x3B7DD8
"""Colour of the reference ghost and its path (blue, as in the paper)."""

OPTIMAL_COLOR = 0xD9443B
"""Colour of the optimal path, and of the optimal robot's parts that have
no colour of their own (red, as in the paper)."""

REFERENCE_OPACITY = 0.3
"""Opacity of the reference ghost."""

OBSTACLE_COLOR = 0xE3A21A
"""RGB colour of the static obstacles (amber)."""

OBSTACLE_OPACITY = 0.35
"""Opacity of the obstacles: translucent, so that the arm behind them shows."""

END_HOLD = 0.5
"""Time in [s] the final pose is held before the animation loops."""


_TUBE_SIDES = 6


def _tube(
    points: np.ndarray, radius: float, sides: int = _TUBE_SIDES
) -> tuple[np.ndarray, np.ndarray]:
    """Triangle mesh of a tube of ``radius`` [m] along a polyline."""
    keep = np.ones(len(points), dtype=bool)
    keep[1:] = np.linalg.norm(np.diff(points, axis=0), axis=1) > 1e-9
    p = points[keep]
    if len(p) < 2:
        p = np.vstack([points[0], points[0] + [0, 0, 1e-6]])
    t = np.gradient(p, axis=0)
    t /= np.linalg.norm(t, axis=1, keepdims=True) + 1e-300
    ref = np.array([0.0, 0.0, 1.0]) if abs(t[0, 2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    n = np.cross(t[0], ref)
    n /= np.linalg.norm(n)
    normals = np.empty_like(p)
    for k in range(len(p)):  # parallel transport of the normal
        n = n - np.dot(n, t[k]) * t[k]
        n /= np.linalg.norm(n) + 1e-300
        normals[k] = n
    binormals = np.cross(t, normals)
    ang = 2 * np.pi * np.arange(sides) / sides
    ring = (
        np.cos(ang)[None, :, None] * normals[:, None]
        + np.sin(ang)[None, :, None] * binormals[:, None]
    )
    verts = (p[:, None] + radius * ring).reshape(-1, 3)
    faces = []
    for k in range(len(p) - 1):
        for s in range(sides):
            a, b = k * sides + s, k * sides + (s + 1) % sides
            c, d = a + sides, b + sides
            faces.append((a, b, d))
            faces.append((a, d, c))
    return verts.astype(np.float32), np.asarray(faces, dtype=np.uint32)


class Recorder:
    """Collects meshcat commands, msgpack-packed, in order."""

    def __init__(self) -> None:
        self.commands: list[bytes] = []

    def send(self, command: Any) -> None:
        import umsgpack

        self.commands.append(umsgpack.packb(command.lower()))

    def set_object(self, path: tuple[str, ...], obj: Any) -> None:
        from meshcat.commands import SetObject
        from meshcat.path import Path as MPath

        self.send(SetObject(obj, path=MPath(path)))

    def set_transform(self, path: tuple[str, ...], matrix: np.ndarray) -> None:
        from meshcat.commands import SetTransform
        from meshcat.path import Path as MPath

        self.send(SetTransform(np.asarray(matrix, dtype=float), MPath(path)))

    def set_property(self, path: tuple[str, ...], key: str, value: Any) -> None:
        from meshcat.commands import SetProperty
        from meshcat.path import Path as MPath

        self.send(SetProperty(key, value, MPath(path)))


def _material(color: int, ghost: bool) -> Any:
    from meshcat.geometry import MeshPhongMaterial

    if ghost:
        # drawn over the solid robot (no depth test) so that it shows where the
        # two motions coincide or the ghost is behind the solid one
        return MeshPhongMaterial(
            color=color,
            opacity=REFERENCE_OPACITY,
            transparent=True,
            depthWrite=False,
            depthTest=False,
        )
    return MeshPhongMaterial(color=color, reflectivity=0.3)


def _part_object(part: Part, color: int, ghost: bool) -> tuple[Any, np.ndarray]:
    """meshcat object of a part and its link-side transform."""
    from meshcat import geometry as g

    mat = _material(color, ghost)
    origin = part.origin
    if part.kind == "box":
        geom = g.Box(list(part.size))
    elif part.kind == "sphere":
        geom = g.Sphere(part.size[0])
    elif part.kind == "cylinder":
        geom = g.Cylinder(part.size[1], part.size[0])
        rx = np.eye(4)
        rx[1:3, 1:3] = [[0.0, -1.0], [1.0, 0.0]]  # three.js cylinders lie along y
        origin = origin @ rx
    else:
        geom = g.TriangularMeshGeometry(part.vertices, part.faces)
    return g.Mesh(geom, mat), origin


def draw_obstacles(rec: Recorder, base: tuple[str, ...], obstacles: tuple) -> None:
    """The static obstacles of one case, translucent, under ``base/obstacles/<name>``."""
    from meshcat import geometry as g

    for k, o in enumerate(obstacles):
        part = Part("obstacles", obstacle_pose(o), o.shape, tuple(o.size))
        obj, origin = _part_object(part, OBSTACLE_COLOR, ghost=False)
        obj = g.Mesh(
            obj.geometry,
            g.MeshPhongMaterial(
                color=OBSTACLE_COLOR, opacity=OBSTACLE_OPACITY, transparent=True, depthWrite=False
            ),
        )
        path = base + ("obstacles", case_slug(o.name, k))
        rec.set_object(path, obj)
        rec.set_transform(path, origin)


def animate_case(
    rec: Recorder,
    anim: Any,
    c: Case,
    parts: list[Part],
    root: tuple[str, ...],
    fps: float,
    n_hold: float,
    tube_r: float,
) -> None:
    """One case's robots (ghost reference, optimal), their animation, paths and markers."""
    from meshcat import geometry as g
    from meshcat.animation import AnimationClip
    from meshcat.path import Path as MPath

    base = root + (c.slug,)
    Tc = np.eye(4)
    Tc[:3, 3] = c.offset
    rec.set_transform(base, Tc)
    for name, ghost in MOTIONS:
        default = REFERENCE_COLOR if ghost else OPTIMAL_COLOR
        for k, p in enumerate(parts):
            if p.link not in c.poses[name]:
                continue
            color = REFERENCE_COLOR if ghost else (p.color if p.color is not None else default)
            obj, origin = _part_object(p, color, ghost)
            rec.set_object(base + (name, p.link, f"v{k}"), obj)
            rec.set_transform(base + (name, p.link, f"v{k}"), origin)
        for link, P in c.poses[name].items():
            clip = AnimationClip(fps=fps)
            quat = quaternions(P[:, :3, :3])
            frames = list(c.times * fps) + [n_hold]
            clip.tracks["position"] = _track(
                "position", "vector3", frames, [*P[:, :3, 3].tolist(), P[-1, :3, 3].tolist()]
            )
            clip.tracks["quaternion"] = _track(
                "quaternion", "quaternion", frames, [*quat.tolist(), quat[-1].tolist()]
            )
            anim.clips[MPath(base + (name, link))] = clip
            rec.set_transform(base + (name, link), P[0])
        v, f = _tube(c.paths[name], tube_r)
        color = REFERENCE_COLOR if ghost else OPTIMAL_COLOR
        rec.set_object(
            base + (f"path_{name}",),
            g.Mesh(g.TriangularMeshGeometry(v, f), g.MeshPhongMaterial(color=color)),
        )
    for tag, point in (("start", c.paths["optimal"][0]), ("goal", c.paths["optimal"][-1])):
        rec.set_object(
            base + (f"{tag}_marker",),
            g.Mesh(g.Sphere(2.5 * tube_r), g.MeshPhongMaterial(color=0x222222)),
        )
        M = np.eye(4)
        M[:3, 3] = point
        rec.set_transform(base + (f"{tag}_marker",), M)


def _track(name: str, jstype: str, frames: list[float], values: list[list[float]]) -> Any:
    from meshcat.animation import AnimationTrack

    return AnimationTrack(name, jstype, frames=[float(f) for f in frames], values=values)
