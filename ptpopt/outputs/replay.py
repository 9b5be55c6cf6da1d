r"""Offline 3D replay of the reference and the optimal motion (meshcat).

:func:`replay_html` writes **one self-contained HTML file** that shows the
robot moving along the reference motion (translucent blue "ghost") and along
the optimal motion (solid) on one timeline, with the end-effector path of
each drawn as a tube (reference blue, optimal red, as in the paper's
Fig. 4). :func:`replay_html_cases` puts several cases on one page, laid out
on a grid (row-major, ``ceil(sqrt(n))`` columns: the paper's four cases (a),
(b), (c), (d) land where they are in its Fig. 4) and sharing one timeline.

How it works. No meshcat server is started. A small in-process recorder
builds meshcat's own commands (:class:`meshcat.commands.SetObject`,
:class:`~meshcat.commands.SetTransform`, :class:`~meshcat.commands.SetProperty`
and :class:`~meshcat.commands.SetAnimation` with a
:class:`meshcat.animation.Animation`), packs each with msgpack exactly as
meshcat's ZMQ bridge does, and writes them base64-encoded into the page next
to meshcat's viewer bundle ``main.min.js`` (inlined). The page decodes them
with ``atob`` and hands them to ``viewer.handle_command_bytearray``: no
``fetch``, no websocket (``viewer.connect()`` is never called), no server.
meshcat's usual play / pause / reset / time-scrubber controls are in the
panel ("Open Controls" at the top right, folder "Animations").

Offline. Nothing in the page refers to the network: there is no ``src=`` or
``href=`` attribute at all, and the part written by ptpopt holds no
``http://`` or ``https://``. The inlined meshcat bundle (three.js, dat.gui,
msgpack, CCapture) contains exactly one URL, ``http://www.w3.org/1999/xhtml``:
the XHTML namespace name passed to ``document.createElementNS``, a string
that is never fetched. Its only network code paths (``WebSocket`` in
``viewer.connect``, texture and file loaders) are never reached by the
scene written here: meshes are sent as raw triangle arrays
(``BufferGeometry``), not as files that a loader would resolve.

Meshes. URDF ``<box>``, ``<cylinder>`` and ``<sphere>`` visuals become meshcat
primitives (no data). ``<mesh>`` files (``.dae``, ``.stl``, ``.obj``,
``.gltf``/``.glb``, which are y-up and turned z-up as Drake does, see
:mod:`ptpopt.model.meshes`; paths and ``package://`` URIs resolved by
:func:`ptpopt.model.library.resolve_package_uri`) are loaded with trimesh
and embedded as float32 vertices and uint32 faces (24 bytes per vertex-face
pair, 4/3 more in base64), with the colour of the mesh file's material, else
the URDF ``<material>``. ``meshes=`` chooses:

* ``"visual"``: the ``<visual>`` meshes as they are;
* ``"collision"``: the ``<collision>`` geometry instead (usually coarse;
  ``"auto"`` when the URDF has no ``<collision>`` at all);
* ``"decimated"``: visual meshes simplified by vertex clustering until all
  copies of them fit in :data:`MESH_BUDGET` bytes;
* ``"auto"`` (default): ``"visual"`` if that fits in :data:`MESH_BUDGET`,
  else ``"decimated"``.

File size (measured with ptpopt 0.1.0, meshcat 0.3.2): the inlined viewer
bundle is 0.85 MB, so a planar 2R replay (primitives only, one case) is
1.0 MB (the two end-effector tubes are most of the rest) and the paper's
four cases on one page 1.4 MB. A UR5 from example-robot-data is 6.3 MB with
``meshes="visual"``, 2.7 MB with ``"auto"`` (decimated) and 1.3 MB with
``"collision"``. Writing takes 0.1-0.7 s.
"""

from __future__ import annotations

import base64
import html
import json
import math
import os
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..collision.obstacles import obstacle_list
from ..exceptions import InvalidInputError, PtpoptError, URDFError
from ..model.library import robot_mesh
from ..model.meshes import z_up_vertices
from ..model.robot import Robot
from ..optimize.result import Result
from ..version import __version__
from .naming import case_slug
from .obstacles import obstacle_corners, obstacle_pose

MESH_BUDGET = 1_500_000
"""Raw mesh bytes (all copies of all meshes on the page) for ``"auto"``.

Base64 adds a third, so ``"auto"`` keeps the mesh part of the HTML under
about 2 MB on top of the 0.85 MB viewer bundle.
"""

MESH_MODES = ("auto", "visual", "collision", "decimated")
"""Valid values of the ``meshes`` argument."""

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

_PATH_POINTS = 120  # samples of each end-effector path tube
_TUBE_SIDES = 6


# --------------------------------------------------------------------------
# geometry of the robot


@dataclass
class _Part:
    """One visual element rigidly attached to a link.

    Attributes:
        link: Link name.
        origin: Link-to-geometry transform, 4x4.
        kind: ``"box"``, ``"cylinder"``, ``"sphere"`` or ``"mesh"``.
        size: Box extents [m], ``(radius, length)`` [m] or ``(radius,)`` [m].
        vertices: Mesh vertices in [m] (geometry frame), ``(n, 3)`` float32.
        faces: Mesh faces, ``(m, 3)`` uint32.
        color: RGB colour as an integer, or ``None`` (use the motion's).
    """

    link: str
    origin: np.ndarray
    kind: str
    size: tuple[float, ...] = ()
    vertices: np.ndarray | None = field(default=None, repr=False)
    faces: np.ndarray | None = field(default=None, repr=False)
    color: int | None = None

    @property
    def nbytes(self) -> int:
        """Raw embedded bytes (0 for primitives)."""
        if self.vertices is None or self.faces is None:
            return 0
        return int(self.vertices.nbytes + self.faces.nbytes)


def _rgb(rgba: Any) -> int | None:
    if rgba is None:
        return None
    c = np.asarray(rgba, dtype=float).ravel()
    if c.size < 3:
        return None
    if c.max() > 1.0:
        c = c / 255.0
    r, g, b = (int(round(255 * min(max(x, 0.0), 1.0))) for x in c[:3])
    return (r << 16) | (g << 8) | b


def _mesh_color(mesh: Any) -> int | None:
    """Main colour of a trimesh mesh from its file's material, if any."""
    visual = getattr(mesh, "visual", None)
    material = getattr(visual, "material", None)
    if material is not None:
        for attr in ("baseColorFactor", "main_color", "diffuse"):
            value = getattr(material, attr, None)
            if value is not None:
                return _rgb(value)
    if visual is not None and getattr(visual, "kind", None) in ("face", "vertex"):
        return _rgb(visual.main_color)
    return None


def _load_mesh_file(path: Path, scale: Any) -> list[tuple[np.ndarray, np.ndarray, int | None]]:
    """Triangles of a mesh file: ``[(vertices, faces, colour), ...]``.

    glTF files (y-up) are turned z-up first, as Drake does
    (:mod:`ptpopt.model.meshes`); the scale applies after.
    """
    import trimesh

    try:
        scene = trimesh.load(str(path), force="scene")
        meshes = scene.dump()
    except Exception as err:  # trimesh raises many kinds
        raise URDFError(f"cannot load mesh {path}: {err}") from None
    s = np.ones(3) if scale is None else np.broadcast_to(np.asarray(scale, float), (3,))
    out = []
    for m in meshes:
        if not hasattr(m, "faces") or len(m.faces) == 0:
            continue
        v = z_up_vertices(path, np.asarray(m.vertices, dtype=float)) * s
        out.append((v.astype(np.float32), np.asarray(m.faces, dtype=np.uint32), _mesh_color(m)))
    return out


def _urdf(robot: Any) -> Any:
    """The robot's URDF parsed by yourdfpy, meshes not loaded."""
    import io

    import yourdfpy

    try:
        return yourdfpy.URDF.load(
            io.BytesIO(robot.urdf_xml.encode()),
            build_scene_graph=False,
            load_meshes=False,
            load_collision_meshes=False,
        )
    except Exception as err:
        raise URDFError(f"yourdfpy cannot parse the robot's URDF: {err}") from None


def _missing(urdf: Any, robot: Any, which: str) -> list[str]:
    """Mesh URIs of the ``which`` elements that cannot be found on disk."""
    out = []
    for link in urdf.robot.links:
        for el in link.visuals if which == "visual" else link.collisions:
            mesh = getattr(el.geometry, "mesh", None)
            if mesh is None:
                continue
            try:
                robot_mesh(robot, mesh.filename)
            except URDFError:
                out.append(str(mesh.filename))
    return sorted(set(out))


def check_meshes(robot: Any, meshes: str = "auto") -> None:
    """Fail before any work if a mesh file the replay needs is missing.

    Args:
        robot: The :class:`ptpopt.Robot` to draw.
        meshes: The mesh mode of :func:`replay_html`.

    Raises:
        InvalidInputError: ``meshes`` is not one of :data:`MESH_MODES`.
        URDFError: A needed mesh file is not found; the message names it
            and suggests ``meshes='collision'`` when those meshes are all there.
    """
    if meshes not in MESH_MODES:
        raise InvalidInputError(f"meshes must be one of {', '.join(MESH_MODES)}, got {meshes!r}")
    urdf = _urdf(robot)
    has_collision = any(link.collisions for link in urdf.robot.links)
    which = "collision" if meshes == "collision" and has_collision else "visual"
    missing = _missing(urdf, robot, which)
    if not missing:
        return
    shown = ", ".join(missing[:3]) + (f" and {len(missing) - 3} more" if len(missing) > 3 else "")
    hint = ""
    if which == "visual" and has_collision and not _missing(urdf, robot, "collision"):
        hint = "; the collision meshes are all there: draw them with meshes='collision'"
    raise URDFError(
        f"{len(missing)} {which} mesh file(s) not found for the replay: {shown}{hint}",
        str(robot.source) if robot.source else None,
    )


def _parts(robot: Any, which: str) -> list[_Part]:
    """All visual (or collision) elements of the robot's links."""
    urdf = _urdf(robot)
    materials = {m.name: m for m in urdf.robot.materials}
    parts: list[_Part] = []
    cache: dict[tuple[str, str], list[tuple[np.ndarray, np.ndarray, int | None]]] = {}
    for link in urdf.robot.links:
        elements = link.visuals if which == "visual" else link.collisions
        for el in elements:
            geom = el.geometry
            if geom is None:
                continue
            origin = np.eye(4) if el.origin is None else np.asarray(el.origin, dtype=float)
            color = None
            mat = getattr(el, "material", None)
            if mat is not None:
                if mat.color is None and mat.name in materials:
                    mat = materials[mat.name]
                if mat.color is not None:
                    color = _rgb(mat.color.rgba)
            if geom.box is not None:
                parts.append(
                    _Part(link.name, origin, "box", tuple(map(float, geom.box.size)), color=color)
                )
            elif geom.cylinder is not None:
                parts.append(
                    _Part(
                        link.name,
                        origin,
                        "cylinder",
                        (float(geom.cylinder.radius), float(geom.cylinder.length)),
                        color=color,
                    )
                )
            elif geom.sphere is not None:
                parts.append(
                    _Part(link.name, origin, "sphere", (float(geom.sphere.radius),), color=color)
                )
            elif geom.mesh is not None:
                path = robot_mesh(robot, geom.mesh.filename)
                key = (str(path), repr(geom.mesh.scale))
                if key not in cache:
                    cache[key] = _load_mesh_file(path, geom.mesh.scale)
                for v, f, c in cache[key]:
                    parts.append(
                        _Part(
                            link.name,
                            origin,
                            "mesh",
                            vertices=v,
                            faces=f,
                            color=c if c is not None else color,
                        )
                    )
    return parts


def _cluster_decimate(v: np.ndarray, f: np.ndarray, cell: float) -> tuple[np.ndarray, np.ndarray]:
    """Vertex-clustering simplification on a grid of ``cell`` [m]."""
    keys = np.floor((v - v.min(axis=0)) / cell).astype(np.int64)
    _, inv, counts = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
    inv = inv.ravel()
    nv = len(counts)
    newv = np.zeros((nv, 3))
    np.add.at(newv, inv, v.astype(float))
    newv /= counts[:, None]
    nf = inv[f.astype(np.int64)]
    keep = (nf[:, 0] != nf[:, 1]) & (nf[:, 1] != nf[:, 2]) & (nf[:, 0] != nf[:, 2])
    nf = nf[keep]
    if len(nf):
        _, first = np.unique(np.sort(nf, axis=1), axis=0, return_index=True)
        nf = nf[np.sort(first)]
    used = np.unique(nf)
    remap = np.full(nv, -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    return newv[used].astype(np.float32), remap[nf].astype(np.uint32)


def _decimate(parts: list[_Part], budget: float) -> list[_Part]:
    """Coarsen the mesh parts until their bytes fit in ``budget``."""
    meshes = [p for p in parts if p.kind == "mesh"]
    if not meshes or sum(p.nbytes for p in meshes) <= budget:
        return parts
    allv = np.concatenate([p.vertices for p in meshes])
    extent = float(np.max(np.ptp(allv, axis=0)))
    cell = extent / 400.0
    for _ in range(30):
        out = []
        for p in parts:
            if p.kind != "mesh":
                out.append(p)
                continue
            v, f = _cluster_decimate(p.vertices, p.faces, cell)
            if len(f):
                out.append(_Part(p.link, p.origin, "mesh", vertices=v, faces=f, color=p.color))
        if sum(p.nbytes for p in out) <= budget:
            return out
        cell *= 1.4
    return out


def _robot_parts(robot: Any, meshes: str, copies: int, budget: float) -> tuple[list[_Part], str]:
    """Parts per ``meshes`` mode; returns the parts and the mode used."""
    if meshes not in MESH_MODES:
        raise InvalidInputError(f"meshes must be one of {', '.join(MESH_MODES)}, got {meshes!r}")
    if meshes == "collision":
        parts = _parts(robot, "collision")
        if parts:
            return parts, "collision"
        meshes = "auto"  # no <collision> elements at all: draw the visuals
    parts = _parts(robot, "visual")
    size = copies * sum(p.nbytes for p in parts)
    if meshes == "visual" or (meshes == "auto" and size <= budget):
        return parts, "visual"
    return _decimate(parts, budget / copies), "decimated"


# --------------------------------------------------------------------------
# kinematics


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


def _quaternions(R: np.ndarray) -> np.ndarray:
    """Quaternions ``[x, y, z, w]`` of rotation matrices, sign-continuous."""
    import pinocchio as pin

    qs = np.array([pin.Quaternion(r).coeffs() for r in R])
    for k in range(1, len(qs)):
        if np.dot(qs[k], qs[k - 1]) < 0:
            qs[k] = -qs[k]
    return qs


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


# --------------------------------------------------------------------------
# the recorder


class _Recorder:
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


def _part_object(part: _Part, color: int, ghost: bool) -> tuple[Any, np.ndarray]:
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


@dataclass
class _Case:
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


def _check_case(label: Any, robot: Any, result: Any) -> None:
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


def _view_axes(robot: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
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


_MOTIONS = (("reference", True), ("optimal", False))
"""The motions drawn per case, and whether each is the ghost."""


def _scene_parts(cases: list[_Case], meshes: str) -> tuple[dict[int, list[_Part]], dict[int, str]]:
    """Geometry per robot (shared between cases of the same robot), within the budget."""
    robots: dict[int, tuple[Any, int]] = {}
    for c in cases:
        r, n = robots.get(id(c.robot), (c.robot, 0))
        robots[id(c.robot)] = (r, n + 2)
    parts_of: dict[int, list[_Part]] = {}
    mode_of: dict[int, str] = {}
    total_copies = sum(n for _, n in robots.values())
    for key, (r, n) in robots.items():
        budget = MESH_BUDGET * n / total_copies
        parts_of[key], mode_of[key] = _robot_parts(r, meshes, n, budget)
    return parts_of, mode_of


def _part_box(p: _Part) -> tuple[np.ndarray, np.ndarray]:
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


def _sample_motions(c: _Case, parts: list[_Part], fps: float, obstacles: tuple = ()) -> None:
    """Poses and paths of one case's motions, and its bounding box (``c.lo``, ``c.hi``).

    The box holds the obstacles too, so that the camera frames them.
    """
    links = sorted({p.link for p in parts} | {c.robot.end_effector})
    frames = _link_frames(c.robot, links)
    c.times = c.result.optimal.sample(1.0 / fps)
    pts = []
    for name, _ in _MOTIONS:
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


def _draw_obstacles(rec: _Recorder, base: tuple[str, ...], obstacles: tuple) -> None:
    """The static obstacles of one case, translucent, under ``base/obstacles/<name>``."""
    from meshcat import geometry as g

    for k, o in enumerate(obstacles):
        part = _Part("obstacles", obstacle_pose(o), o.shape, tuple(o.size))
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


def _layout(cases: list[_Case]) -> tuple[int, np.ndarray, np.ndarray]:
    """Place the cases on a grid in the view plane (``c.offset``); columns and scene box."""
    _, right, up = _view_axes(cases[0].robot)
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


def _animate_case(
    rec: _Recorder,
    anim: Any,
    c: _Case,
    parts: list[_Part],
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
    for name, ghost in _MOTIONS:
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
            quat = _quaternions(P[:, :3, :3])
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


def _camera(robot: Any, half: np.ndarray) -> dict[str, Any]:
    """The camera that fits the scene's bounding box (vertical fov 40 deg)."""
    toward, right, up = _view_axes(robot)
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


def _meta(
    cases: list[_Case], title: str, fps: float, camera: Any, modes: Any, ncol: int,
    obstacles: tuple = (),
) -> dict[str, Any]:  # fmt: skip
    """The page's metadata (also embedded in the page, see :func:`read_replay_meta`)."""
    return {
        "obstacles": [
            {
                "name": o.name,
                "shape": o.shape,
                "size": list(o.size),
                "position": list(o.position),
                "rpy": list(o.rpy),
            }
            for o in obstacles
        ],
        "ptpopt": _version(),
        "title": title,
        "fps": fps,
        "frames": [len(c.times) for c in cases],
        "hold": END_HOLD,
        "camera": camera,
        "meshes": sorted(set(modes)),
        "cases": [
            {
                "label": c.label,
                "slug": c.slug,
                "robot": c.robot.name,
                "position": _grid_name(k, len(cases), ncol),
                "duration": c.result.duration,
                "frames": len(c.times),
                "energy_ref": c.result.energy_ref,
                "energy_opt": c.result.energy_opt,
                "saving_percent": c.result.saving_percent,
                "motions": [m for m, _ in _MOTIONS],
            }
            for k, c in enumerate(cases)
        ],
    }


def _render_cases(
    cases: list[_Case], *, fps: float, title: str, meshes: str, obstacles: tuple = ()
) -> tuple[str, dict[str, Any]]:
    """Build the HTML page text and its metadata."""
    from meshcat.animation import Animation
    from meshcat.commands import SetAnimation

    rec = _Recorder()
    root = ("meshcat", "ptpopt")
    parts_of, mode_of = _scene_parts(cases, meshes)
    max_T = max(c.result.duration for c in cases)
    for c in cases:
        _sample_motions(c, parts_of[id(c.robot)], fps, obstacles)
    ncol, lo, hi = _layout(cases)
    centre = 0.5 * (lo + hi)
    half = 0.5 * (hi - lo)
    T = np.eye(4)
    T[:3, 3] = -centre
    rec.set_transform(root, T)
    extent = float(np.max(hi - lo))
    tube_r = max(0.004 * extent, 5e-4)
    # static scene and animation: robots, paths, markers
    anim = Animation(default_framerate=fps)
    n_hold = (max_T + END_HOLD) * fps
    for c in cases:
        _animate_case(rec, anim, c, parts_of[id(c.robot)], root, fps, n_hold, tube_r)
        _draw_obstacles(rec, root + (c.slug,), obstacles)
    # floor grid below the scene, axes hidden (the base is not at the origin)
    G = np.eye(4)
    G[1:3, 1:3] = [[0.0, -1.0], [1.0, 0.0]]  # meshcat's own grid rotation (x-y plane)
    G[2, 3] = lo[2] - centre[2] - 0.02 * extent
    rec.set_transform(("Grid",), G)
    rec.set_property(("Axes",), "visible", False)
    rec.send(SetAnimation(anim, play=True, repetitions=1_000_000))
    camera = _camera(cases[0].robot, half)
    meta = _meta(cases, title, fps, camera, mode_of.values(), ncol, obstacles)
    return _page(rec.commands, meta), meta


def _track(name: str, jstype: str, frames: list[float], values: list[list[float]]) -> Any:
    from meshcat.animation import AnimationTrack

    return AnimationTrack(name, jstype, frames=[float(f) for f in frames], values=values)


def _grid_name(k: int, n: int, ncol: int) -> str:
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


def _version() -> str:
    return __version__


def _viewer_bundle() -> str:
    import meshcat

    path = Path(meshcat.viewer_assets_path()) / "dist" / "main.min.js"
    try:
        js = path.read_text(encoding="utf-8")
    except OSError as err:
        raise PtpoptError(f"meshcat's viewer bundle is missing: {err}") from None
    return js.replace("</script", "<\\/script")


def _json_for_script(obj: Any) -> str:
    return json.dumps(obj, separators=(",", ":")).replace("<", "\\u003c").replace(">", "\\u003e")


_BOOT = r"""
(function () {
  var status = document.getElementById("ptpopt-status");
  function fail(msg) {
    status.textContent = "error: " + msg;
    document.body.setAttribute("data-ptpopt", "error");
    document.title = "ptpopt replay: error";
  }
  window.addEventListener("error", function (e) { fail(e.message || String(e)); });
  try {
    var meta = JSON.parse(document.getElementById("ptpopt-meta").textContent);
    var cmds = JSON.parse(document.getElementById("ptpopt-scene").textContent);
    var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
    window.viewer = viewer;
    for (var k = 0; k < cmds.length; k++) {
      var bin = atob(cmds[k]);
      var buf = new Uint8Array(bin.length);
      for (var i = 0; i < bin.length; i++) buf[i] = bin.charCodeAt(i);
      viewer.handle_command_bytearray(buf);
    }
    var cam = meta.camera;
    viewer.camera.fov = cam.fov;
    viewer.camera.position.set(cam.position[0], cam.position[1], cam.position[2]);
    viewer.controls.target.set(cam.target[0], cam.target[1], cam.target[2]);
    viewer.controls.update();
    viewer.set_dirty();
    var m = /[#&]t=([0-9.eE+-]+)/.exec(window.location.hash);
    if (m) {
      var t = parseFloat(m[1]);
      viewer.animator.pause();
      viewer.animator.seek(t);
      viewer.animator.display_progress(t);
    }
    if (!/[#&]controls=0/.test(window.location.hash)) viewer.gui.open();
    status.textContent = "ready: " + cmds.length + " commands";
    document.body.setAttribute("data-ptpopt", "ready");
    document.title = meta.title;
  } catch (e) {
    fail(e && e.message ? e.message : String(e));
  }
})();
"""

CONTROLS_WIDTH = 245 + 15
"""Width in [px] meshcat's controls panel takes at the page's top right
(dat.gui's default 245 px, placed at ``right: 0``, plus 15 px for a scroll bar)."""

LEGEND_LEFT = 8
"""The legend's distance from the left edge in [px]."""

LEGEND_CLEAR = LEGEND_LEFT + CONTROLS_WIDTH + 24
"""The legend is at most ``100vw - LEGEND_CLEAR`` px wide (its padding
included), so it ends 24 px left of the controls panel at any window width
(at 800 x 600 it ends at 508 px; the panel starts at 555 px); long case labels wrap."""

_STYLE = """
body { margin: 0; font-family: sans-serif; }
#meshcat-pane { width: 100vw; height: 100vh; overflow: hidden; }
#ptpopt-legend { position: absolute; left: LEGEND_LEFTpx; top: 8px; padding: 6px 10px;
  box-sizing: border-box; max-width: calc(100vw - LEGEND_CLEARpx);
  background: rgba(255,255,255,0.85); border-radius: 4px; font-size: 13px;
  line-height: 1.35; }
#ptpopt-legend h1 { font-size: 14px; margin: 0 0 4px 0; }
#ptpopt-legend .sw { display: inline-block; width: 18px; height: 8px; margin-right: 4px; }
#ptpopt-legend table { border-collapse: collapse; }
#ptpopt-legend td { padding: 0 6px 0 0; white-space: nowrap; }
#ptpopt-legend td:first-child { white-space: normal; }
#ptpopt-status { display: none; }
""".replace("LEGEND_LEFT", str(LEGEND_LEFT)).replace("LEGEND_CLEAR", str(LEGEND_CLEAR))


def _legend(meta: dict[str, Any]) -> str:
    ref = f"#{REFERENCE_COLOR:06x}"
    opt = f"#{OPTIMAL_COLOR:06x}"
    rows = []
    for c in meta["cases"]:
        where = f" ({html.escape(c['position'])})" if c["position"] else ""
        rows.append(
            f"<tr><td><b>{html.escape(c['label'])}</b>{where}</td>"
            f"<td>T = {c['duration']:.3f} s</td>"
            f"<td>E<sub>ref</sub> = {c['energy_ref']:.4g} J</td>"
            f"<td>E<sub>opt</sub> = {c['energy_opt']:.4g} J</td>"
            f"<td>&minus;{c['saving_percent']:.1f} %</td></tr>"
        )
    obstacles = ""
    if meta["obstacles"]:
        names = html.escape(", ".join(o["name"] for o in meta["obstacles"]))
        obstacles = (
            f' &nbsp; <span class="sw" style="background:#{OBSTACLE_COLOR:06x};opacity:0.6">'
            f"</span>obstacles ({names})"
        )
    return (
        f'<div id="ptpopt-legend"><h1>{html.escape(meta["title"])}</h1>'
        f'<span class="sw" style="background:{ref};opacity:0.6"></span>reference '
        f'(translucent) &nbsp; <span class="sw" style="background:{opt}"></span>optimal '
        f"(solid); lines: end-effector paths{obstacles}"
        f"<table>{''.join(rows)}</table>"
        "<small>Play / pause / time: controls panel, folder Animations.</small></div>"
    )


def _page(commands: list[bytes], meta: dict[str, Any]) -> str:
    scene = _json_for_script([base64.b64encode(c).decode("ascii") for c in commands])
    return (
        '<!DOCTYPE html>\n<html>\n<head>\n<meta charset="utf-8">\n'
        f"<title>{html.escape(meta['title'])} (loading)</title>\n"
        f'<style>{_STYLE}</style>\n</head>\n<body data-ptpopt="loading">\n'
        '<div id="meshcat-pane"></div>\n'
        f"{_legend(meta)}\n"
        '<div id="ptpopt-status">loading</div>\n'
        f'<script type="application/json" id="ptpopt-meta">{_json_for_script(meta)}</script>\n'
        f'<script type="application/json" id="ptpopt-scene">{scene}</script>\n'
        "<!-- meshcat viewer bundle (meshcat-python, MIT licence), inlined -->\n"
        f"<script>\n{_viewer_bundle()}\n</script>\n"
        f"<script>{_BOOT}</script>\n"
        "</body>\n</html>\n"
    )


def _write(text: str, path: str | os.PathLike[str]) -> Path:
    out = Path(path)
    if out.suffix.lower() not in (".html", ".htm"):
        raise InvalidInputError(
            f"the replay is an HTML file; give a path ending in .html, got {out}"
        )
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(text, encoding="utf-8")
    except OSError as err:
        raise PtpoptError(f"cannot write {out}: {err}") from None
    return out


def _check_fps(fps: float) -> float:
    if (
        isinstance(fps, bool)
        or not isinstance(fps, (int, float))
        or not (math.isfinite(fps) and 1 <= fps <= 1000)
    ):
        raise InvalidInputError(f"fps must be a number in [1, 1000] frames/s, got {fps!r}")
    return float(fps)


def replay_html(
    robot: Any,
    result: Any,
    path: str | os.PathLike[str],
    *,
    fps: float = 50,
    title: str | None = None,
    meshes: str = "auto",
    obstacles: Any = None,
) -> Path:
    """Write an offline HTML replay of the reference and the optimal motion.

    The reference motion is drawn as a translucent blue ghost, the optimal
    one solid, both moving on one timeline (looping, with the final pose
    held :data:`END_HOLD` s); their end-effector paths are tubes (blue and
    red), with markers at the start and goal. The page needs no server and
    no network (see the module docstring). Opening it with ``#t=0.4``
    appended to the URL pauses the animation at 0.4 s; ``#controls=0``
    leaves the controls panel closed.

    Args:
        robot: The :class:`ptpopt.Robot` the result was computed for.
        result: The :class:`ptpopt.Result` of :func:`ptpopt.optimize`.
        path: Output file, ending in ``.html``; parent folders are created.
        fps: Animation key frames per second of motion time, in [1/s]
            (1 to 1000). The trajectory is sampled at ``1/fps`` s with ``T``
            included; the browser interpolates between key frames.
        title: Page title; default ``"<robot>: reference vs optimal"``.
        meshes: ``"auto"``, ``"visual"``, ``"collision"`` or ``"decimated"``
            (see the module docstring).
        obstacles: Static obstacles to draw (translucent amber): an obstacle
            TOML file or :class:`ptpopt.collision.Obstacle` objects, in the
            base frame; ``None`` draws none. Listed in the legend and in the
            page's metadata (``obstacles``).

    Returns:
        The path written.

    Expected size: 1.0 MB for the bundled ``planar_2r`` (0.85 MB of it is
    meshcat's viewer bundle); for a UR5 of example-robot-data 2.7 MB with
    ``meshes="auto"``, 6.3 MB with ``"visual"``, 1.3 MB with
    ``"collision"``.

    Raises:
        InvalidInputError: Bad ``fps``, ``meshes`` or ``path``, or a result
            that does not belong to the robot.
        URDFError: A mesh file cannot be found or read.
        PtpoptError: The file cannot be written.
    """
    return replay_html_cases(
        [("", robot, result)], path, fps=fps, title=title, meshes=meshes, obstacles=obstacles
    )


def replay_html_cases(
    cases: Sequence[tuple[str, Any, Any]],
    path: str | os.PathLike[str],
    *,
    fps: float = 50,
    title: str | None = None,
    meshes: str = "auto",
    obstacles: Any = None,
) -> Path:
    """Write one offline HTML page replaying several cases side by side.

    The cases are laid out on a grid in the view plane, row-major, with
    ``ceil(sqrt(n))`` columns (four cases: a 2 x 2 grid, the first two on
    the top row), all on **one** shared timeline: each case plays its own
    motion from time 0 and holds its final pose until the longest one has
    finished. A legend in the page lists each case's label, grid position,
    cycle time and energies. Otherwise as :func:`replay_html`.

    Args:
        cases: ``(label, robot, result)`` triples; labels name the cases in
            the legend (e.g. ``"(a) righty, gravity"``).
        path: Output file, ending in ``.html``.
        fps: Key frames per second of motion time, in [1/s].
        title: Page title; default ``"ptpopt: reference vs optimal"``.
        meshes: Mesh mode, as in :func:`replay_html`.
        obstacles: Static obstacles drawn in every case, as in :func:`replay_html`.

    Returns:
        The path written.

    Expected size: 1.4 MB for the paper's four 2R cases.

    Raises:
        InvalidInputError: No cases, a malformed case, bad ``fps``,
            ``meshes``, ``path`` or ``obstacles``.
        URDFError: A mesh file cannot be found or read.
        PtpoptError: The file cannot be written.
    """
    fps = _check_fps(fps)
    obs = obstacle_list(obstacles)
    if meshes not in MESH_MODES:
        raise InvalidInputError(f"meshes must be one of {', '.join(MESH_MODES)}, got {meshes!r}")
    items = list(cases)
    if not items:
        raise InvalidInputError("cases is empty: give at least one (label, robot, result)")
    built = []
    for k, case in enumerate(items):
        if not isinstance(case, (tuple, list)) or len(case) != 3:
            raise InvalidInputError(
                f"case {k} must be a (label, robot, result) triple, got {case!r}"
            )
        label, robot, result = case
        _check_case(label, robot, result)
        check_meshes(robot, meshes)
        built.append(_Case(str(label), robot, result, case_slug(str(label), k, numbered=True)))
    if title is None:
        title = (
            f"{built[0].robot.name}: reference vs optimal"
            if len(built) == 1
            else "ptpopt: reference vs optimal"
        )
    text, _ = _render_cases(built, fps=fps, title=title, meshes=meshes, obstacles=obs)
    return _write(text, path)


def read_replay_meta(path: str | os.PathLike[str]) -> dict[str, Any]:
    """The metadata block of a replay written by this module.

    Args:
        path: An HTML file written by :func:`replay_html` or
            :func:`replay_html_cases`.

    Returns:
        The metadata: ``title``, ``fps``, ``frames`` per case, ``meshes``
        modes used, and per case its ``label``, ``duration`` [s],
        ``energy_ref`` and ``energy_opt`` [J].

    Raises:
        PtpoptError: The file cannot be read or holds no ptpopt metadata.
    """
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as err:
        raise PtpoptError(f"cannot read {path}: {err}") from None
    m = re.search(r'<script type="application/json" id="ptpopt-meta">(.*?)</script>', text, re.S)
    if m is None:
        raise PtpoptError(f"{path} is not a ptpopt replay (no metadata block)")
    return json.loads(m.group(1))


BROWSERS = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable", "chrome")
"""Browser executables tried by :func:`find_browser`, in order."""

BROWSER_FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--enable-unsafe-swiftshader",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--proxy-server=127.0.0.1:9",
)
"""Flags of the headless, network-less browser run by :func:`screenshot`."""


def find_browser() -> str | None:
    """Path of a Chromium-family browser on ``PATH``, or ``None``."""
    import shutil

    for name in BROWSERS:
        found = shutil.which(name)
        if found:
            return found
    return None


def screenshot(
    html_path: str | os.PathLike[str],
    png_path: str | os.PathLike[str],
    *,
    time: float | None = None,
    size: tuple[int, int] = (1280, 720),
    controls: bool = True,
    budget: float = 3.0,
    browser: str | None = None,
) -> Path:
    """Screenshot a replay page with headless Chromium, without network.

    Args:
        html_path: A page written by :func:`replay_html` or
            :func:`replay_html_cases`.
        png_path: Output PNG file.
        time: Motion time in [s] to pause the animation at; ``None`` lets
            it play for ``budget`` seconds of virtual time.
        size: Window ``(width, height)`` in [px].
        controls: Show meshcat's controls panel.
        budget: Virtual time in [s] the page runs before the shot.
        browser: Browser executable; default :func:`find_browser`.

    Returns:
        ``png_path``.

    Raises:
        PtpoptError: No browser, or the browser failed to write the PNG.
    """
    import subprocess
    import tempfile

    exe = browser or find_browser()
    if exe is None:
        raise PtpoptError(
            f"no Chromium browser found (tried {', '.join(BROWSERS)}); "
            "install one, e.g. apt-get install -y chromium"
        )
    out = Path(png_path).resolve()
    out.parent.mkdir(parents=True, exist_ok=True)
    frag = [] if time is None else [f"t={float(time):g}"]
    if not controls:
        frag.append("controls=0")
    url = Path(html_path).resolve().as_uri() + ("#" + "&".join(frag) if frag else "")
    with tempfile.TemporaryDirectory() as profile:
        cmd = [
            exe,
            *BROWSER_FLAGS,
            f"--user-data-dir={profile}",
            f"--window-size={int(size[0])},{int(size[1])}",
            f"--virtual-time-budget={int(budget * 1000)}",
            f"--screenshot={out}",
            url,
        ]
        try:
            run = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
        except (OSError, subprocess.TimeoutExpired) as err:
            raise PtpoptError(f"browser failed: {err}") from None
    if not out.is_file():
        raise PtpoptError(f"the browser wrote no screenshot: {run.stderr[-500:]}")
    return out
