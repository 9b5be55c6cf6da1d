"""The robot's collision geometry: its URDF's ``<collision>`` elements, meshes as hulls."""

from __future__ import annotations

import copy
from typing import Any

import coal
import pinocchio as pin
from lxml import etree

from ..exceptions import URDFError
from ..model.library import robot_mesh
from ..model.meshes import R_Z_UP_FROM_Y_UP, file_frame_scale, is_y_up
from ..model.robot import Robot


def robot_geometry(robot: Robot, visual_fallback: bool, convex: bool) -> tuple[Any, Any]:
    """Pinocchio's collision geometry of ``robot`` (meshes as convex hulls if asked)."""
    xml, fallback_links = _collision_xml(robot, visual_fallback)
    try:
        geom = pin.buildGeomFromUrdfString(robot.model, xml, pin.COLLISION)
    except (RuntimeError, ValueError) as err:
        raise URDFError(
            f"Pinocchio cannot build the collision geometry: {err}",
            str(robot.source) if robot.source else None,
        ) from None
    if convex:
        for g in geom.geometryObjects:
            if isinstance(g.geometry, coal.BVHModelBase):
                g.geometry.buildConvexHull(True, "Qt")
                g.geometry = g.geometry.convex
    return geom, fallback_links


def _collision_xml(robot: Robot, visual_fallback: bool) -> tuple[str, tuple[str, ...]]:
    """The robot's XML with absolute mesh paths and visual fallbacks."""
    try:
        root = etree.fromstring(robot.urdf_xml.encode())
    except etree.XMLSyntaxError as err:  # pragma: no cover - load_robot wrote it
        raise URDFError(f"malformed robot XML: {err}") from None
    fallback = []
    for link in root.findall("link"):
        if visual_fallback and link.find("collision") is None and link.findall("visual"):
            for vis in link.findall("visual"):
                col = etree.SubElement(link, "collision")
                for tag in ("origin", "geometry"):
                    el = vis.find(tag)
                    if el is not None:
                        col.append(copy.deepcopy(el))
            fallback.append(link.get("name"))
        for el in link.findall("visual"):
            link.remove(el)  # not needed; avoids resolving their meshes
    for col in root.iter("collision"):
        for mesh in col.iter("mesh"):
            uri = mesh.get("filename")
            if uri:
                path = robot_mesh(robot, uri)
                mesh.set("filename", str(path))
                if is_y_up(path):
                    _turn_z_up(col, mesh)
    return etree.tostring(root, encoding="unicode"), tuple(fallback)


def _turn_z_up(col: Any, mesh: Any) -> None:
    """Make a y-up (glTF) mesh z-up, as Drake does: ``<origin>`` times ``R_GF``,
    the scale in the file's axes (:mod:`ptpopt.model.meshes`)."""
    origin = col.find("origin")
    if origin is None:
        origin = etree.SubElement(col, "origin")
    rpy = [float(x) for x in origin.get("rpy", "0 0 0").split()]
    R = pin.rpy.rpyToMatrix(*rpy) @ R_Z_UP_FROM_Y_UP
    origin.set("rpy", " ".join(repr(float(x)) for x in pin.rpy.matrixToRpy(R)))
    scale = [float(x) for x in mesh.get("scale", "1 1 1").split()]
    mesh.set("scale", " ".join(repr(x) for x in file_frame_scale(scale)))
