"""The robot's geometry for the replay: URDF visuals, collisions or meshes, within a budget.

URDF ``<box>``, ``<cylinder>`` and ``<sphere>`` elements become meshcat
primitives; ``<mesh>`` files are loaded with trimesh (glTF turned z-up) and,
in ``"decimated"`` mode, simplified by vertex clustering until all their
copies fit in :data:`MESH_BUDGET` bytes.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ...exceptions import InvalidInputError, URDFError
from ...model.library import robot_mesh
from ...model.meshes import z_up_vertices

MESH_BUDGET = 1_500_000
"""Raw mesh bytes (all copies of all meshes on the page) for ``"auto"``.

Base64 adds a third, so ``"auto"`` keeps the mesh part of the HTML under
about 2 MB on top of the 0.85 MB viewer bundle.
"""

MESH_MODES = ("auto", "visual", "collision", "decimated")
"""Valid values of the ``meshes`` argument."""


@dataclass
class Part:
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


def _parts(robot: Any, which: str) -> list[Part]:
    """All visual (or collision) elements of the robot's links."""
    urdf = _urdf(robot)
    materials = {m.name: m for m in urdf.robot.materials}
    parts: list[Part] = []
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
                    Part(link.name, origin, "box", tuple(map(float, geom.box.size)), color=color)
                )
            elif geom.cylinder is not None:
                parts.append(
                    Part(
                        link.name,
                        origin,
                        "cylinder",
                        (float(geom.cylinder.radius), float(geom.cylinder.length)),
                        color=color,
                    )
                )
            elif geom.sphere is not None:
                parts.append(
                    Part(link.name, origin, "sphere", (float(geom.sphere.radius),), color=color)
                )
            elif geom.mesh is not None:
                path = robot_mesh(robot, geom.mesh.filename)
                key = (str(path), repr(geom.mesh.scale))
                if key not in cache:
                    cache[key] = _load_mesh_file(path, geom.mesh.scale)
                for v, f, c in cache[key]:
                    parts.append(
                        Part(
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


def _decimate(parts: list[Part], budget: float) -> list[Part]:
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
                out.append(Part(p.link, p.origin, "mesh", vertices=v, faces=f, color=p.color))
        if sum(p.nbytes for p in out) <= budget:
            return out
        cell *= 1.4
    return out


def robot_parts(robot: Any, meshes: str, copies: int, budget: float) -> tuple[list[Part], str]:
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
