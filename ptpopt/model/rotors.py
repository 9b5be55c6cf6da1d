"""Motor rotors as bodies of their own in the URDF handed to Pinocchio.

The rotor of joint ``j`` sits on the *parent* link of ``j``, coaxial with
``j``, and turns at ``kr`` times the joint speed (a URDF mimic joint with
multiplier ``kr``); it has only its axial inertia ``Im``.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from lxml import etree

from ..exceptions import URDFError
from .drives import Drive
from .urdf import num, vec

ROTOR_SUFFIX = "__ptpopt_rotor"
"""Suffix of the generated rotor links and joints."""


def add_rotor(root: Any, joint: Any, drive: Drive, where: str) -> None:
    """Append a rotor link on the joint's parent, coaxial, mimic x kr."""
    name = joint.get("name") + ROTOR_SUFFIX
    axis = vec(joint.find("axis"), "xyz", "1 0 0", where)
    norm = float(np.linalg.norm(axis))
    if norm == 0:
        raise URDFError(f"joint {joint.get('name')!r} has a zero axis", where)
    axis = axis / norm
    inertia = drive.rotor_inertia * np.outer(axis, axis)
    link = etree.SubElement(root, "link", name=name)
    inertial = etree.SubElement(link, "inertial")
    etree.SubElement(inertial, "mass", value="0")
    etree.SubElement(
        inertial,
        "inertia",
        ixx=num(inertia[0, 0]),
        iyy=num(inertia[1, 1]),
        izz=num(inertia[2, 2]),
        ixy=num(inertia[0, 1]),
        ixz=num(inertia[0, 2]),
        iyz=num(inertia[1, 2]),
    )
    rj = etree.SubElement(root, "joint", name=name, type="revolute")
    etree.SubElement(rj, "parent", link=joint.find("parent").get("link"))
    etree.SubElement(rj, "child", link=name)
    origin = joint.find("origin")
    if origin is not None:
        rj.append(copy.deepcopy(origin))
    etree.SubElement(rj, "axis", xyz=" ".join(num(x) for x in axis))
    etree.SubElement(rj, "limit", lower="-1e30", upper="1e30", effort="1e30", velocity="1e30")
    etree.SubElement(
        rj, "mimic", joint=joint.get("name"), multiplier=num(drive.gear_ratio), offset="0"
    )


def add_rotors(
    root: Any,
    joints: Mapping[str, Any],
    actuated: Sequence[str],
    drives: Mapping[str, Drive],
    where: str,
) -> None:
    """A rotor body for every revolute actuated joint (``rotor_model="exact"``)."""
    for jname in actuated:
        if joints[jname].get("type") == "revolute":
            add_rotor(root, joints[jname], drives[jname], where)
