"""Motor rotors: folded exactly into a rotor-free Pinocchio model.

The rotor of joint ``j`` sits on the *parent* link ``p`` of ``j``, coaxial
with ``j``, and turns at ``kr`` times the joint speed; it has only its axial
inertia ``Im`` (no mass: a motor's mass is part of the link it is bolted to).
With ``a`` the joint axis, ``x = a . w_p`` the parent's angular velocity
about it and ``y = qdot_j``, the rotor's kinetic energy is

    T_r = Im (x + kr y)^2 / 2 = Im (1 - kr) x^2 / 2 + kr Im (x + y)^2 / 2
          + kr (kr - 1) Im y^2 / 2,

and ``x + y = a . w_c`` is the child's angular velocity about the same axis
(``a`` is fixed in both links). So the three terms are the kinetic energy of
a massless axial inertia ``(1 - kr) Im`` on the parent body, of one
``kr Im`` on the child body, and of an armature ``kr (kr - 1) Im`` on the
joint. The Lagrangian is the same function of ``(q, qdot)`` as with the
rotor as a body of its own (a mimic joint), so are the equations of motion:
inverse dynamics, mass matrix and gravity are exact, including the paper's
coupling terms ``Im2`` in ``m11`` and ``kr2 Im2`` in ``m12`` (eqs. 4-6) and
the gyroscopic torques, at the cost of a model without rotor joints.
:func:`fold_rotors` does this; the body on the parent may have a negative
axial inertia, which no algorithm used here minds (the sum is the true one).

:func:`add_rotors` and :func:`rotor_body_model` build the other, direct form
(rotor links and URDF mimic joints, twice the joints); it is the reference
the folded model is tested against.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import pinocchio as pin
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
    """A rotor body for every revolute actuated joint (the reference form)."""
    for jname in revolute_rotors(joints, actuated):
        add_rotor(root, joints[jname], drives[jname], where)


def revolute_rotors(joints: Mapping[str, Any], actuated: Sequence[str]) -> list[str]:
    """The actuated joints that carry a rotor: the revolute ones."""
    return [j for j in actuated if joints[j].get("type") == "revolute"]


def _add_axial_inertia(model: Any, body: int, axis: np.ndarray, value: float) -> None:
    """Add the massless inertia ``value * axis axis^T`` to Pinocchio body ``body``."""
    inertia = pin.Inertia(model.inertias[body])
    # set through the attribute: the constructor refuses a non-positive inertia
    inertia.inertia = inertia.inertia + value * np.outer(axis, axis)
    model.inertias[body] = inertia


def joint_axis(model: Any, jid: int) -> np.ndarray:
    """Unit axis of revolute Pinocchio joint ``jid`` in its own frame."""
    jmodel = model.joints[jid]
    jdata = jmodel.createData()
    jmodel.calc(jdata, pin.neutral(model))
    axis = np.asarray(jdata.S).reshape(6, -1)[3:, 0]
    return axis / np.linalg.norm(axis)


def fold_rotors(
    model: Any,
    joints: Mapping[str, Any],
    actuated: Sequence[str],
    drives: Mapping[str, Drive],
) -> None:
    """Give a rotor-free ``model`` the rotors of its revolute actuated joints, exactly.

    Per rotor: ``kr Im`` about the axis on the joint's body, ``(1 - kr) Im``
    on its parent's body (dropped when the parent is the world), armature
    ``kr (kr - 1) Im`` (see the module docstring). ``model.armature`` of those
    joints is overwritten.
    """
    for jname in revolute_rotors(joints, actuated):
        d = drives[jname]
        im, kr = d.rotor_inertia, d.gear_ratio
        jid = model.getJointId(jname)
        axis = joint_axis(model, jid)
        model.armature[model.joints[jid].idx_v] = kr * (kr - 1.0) * im
        _add_axial_inertia(model, jid, axis, kr * im)
        parent = model.parents[jid]
        if parent > 0:
            # the rotor's frame is joint jid's placement in the parent body
            in_parent = model.jointPlacements[jid].rotation @ axis
            _add_axial_inertia(model, parent, in_parent, (1.0 - kr) * im)


def rotor_body_model(robot: Any) -> Any:
    """The reference model of ``robot``: rotors as bodies of their own (mimic joints).

    Built from ``robot.urdf_xml`` (the rotor-free URDF the robot's model was
    built from) with :func:`add_rotors`; prismatic joints keep their
    armature, gravity is the robot's. Twice the joints of ``robot.model``,
    the same dynamics up to rounding; for tests and checks, not the hot path.
    """
    root = etree.fromstring(robot.urdf_xml.encode())
    joints = {j.get("name"): j for j in root.findall("joint")}
    add_rotors(root, joints, robot.joint_names, robot.drives, "rotor reference")
    model = pin.buildModelFromXML(etree.tostring(root, encoding="unicode"), mimic=True)
    for k, jname in enumerate(robot.joint_names):
        if joints[jname].get("type") == "prismatic":
            model.armature[k] = robot.drives[jname].reflected_inertia
    model.gravity.linear = np.array(robot.gravity)
    return model
