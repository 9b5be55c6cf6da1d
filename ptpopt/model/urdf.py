"""URDF reading for the robot model: parse, validate, find the serial chain, lock joints.

Everything here works on the ``lxml`` tree of a URDF, before Pinocchio sees
it; :func:`ptpopt.model.robot.load_robot` calls these steps in order.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin
from lxml import etree

from ..exceptions import InvalidInputError, JointLimitViolation, UnknownJointError, URDFError

ACTUATED_TYPES = ("revolute", "continuous", "prismatic")


def num(x: Any) -> str:
    """A float as URDF text, exactly (``repr``)."""
    return repr(float(x))


def float_attr(el: Any, attr: str, default: float, where: str) -> float:
    """A numeric attribute of ``el``, ``default`` when absent."""
    raw = el.get(attr)
    if raw is None:
        return default
    try:
        return float(raw)
    except ValueError:
        raise URDFError(f"{where}: attribute {attr}={raw!r} is not a number") from None


def vec(el: Any, attr: str, default: str, where: str) -> np.ndarray:
    """A 3-vector attribute of ``el`` (``default`` when it or ``el`` is absent)."""
    raw = el.get(attr, default) if el is not None else default
    try:
        out = np.array([float(x) for x in raw.split()])
    except ValueError:
        raise URDFError(f"{where}: {attr}={raw!r} is not a vector of 3 numbers") from None
    if out.shape != (3,):
        raise URDFError(f"{where}: {attr}={raw!r} is not a vector of 3 numbers")
    return out

@dataclass
class Tree:
    """The validated kinematic tree of a URDF.

    Attributes:
        joints: ``<joint>`` elements by name.
        links: Link names.
        parent_of: Parent link of each child link.
        joint_of_child: The joint whose child each link is.
        where: The URDF's path (for error messages).
    """

    joints: dict[str, Any]
    links: list[str]
    parent_of: dict[str, str]
    joint_of_child: dict[str, str]
    where: str

    def depth(self, link: str) -> int:
        """Joints between ``link`` and the root."""
        d = 0
        while link in self.parent_of:
            link = self.parent_of[link]
            d += 1
            if d > len(self.links):
                raise URDFError("the kinematic tree has a loop", self.where)
        return d

    def ancestors(self, link: str) -> set[str]:
        """The joints between ``link`` and the root."""
        out = set()
        while link in self.parent_of:
            out.add(self.joint_of_child[link])
            link = self.parent_of[link]
        return out


def read_tree(root: Any, where: str) -> Tree:
    """Names, masses, parents and the single root of a URDF, checked.

    Raises:
        URDFError: No links, names used twice, a negative mass, a joint
            without parent or child, a link with two parents, an unknown
            link, not exactly one root.
    """
    joints = {j.get("name"): j for j in root.findall("joint")}
    links = [link.get("name") for link in root.findall("link")]
    if not links:
        raise URDFError("no <link> elements", where)
    for kind, names in (("joint", [j.get("name") for j in root.findall("joint")]), ("link", links)):
        dup = sorted({n for n in names if names.count(n) > 1 and n is not None})
        if dup:
            raise URDFError(f"{kind} name(s) used twice: {', '.join(dup)}", where)
    for link in root.findall("link"):
        mass = link.find("inertial/mass")
        if mass is not None and float_attr(mass, "value", 0.0, f"link {link.get('name')!r}") < 0:
            raise URDFError(f"link {link.get('name')!r} has a negative mass", where)
    parent_of: dict[str, str] = {}
    joint_of_child: dict[str, str] = {}
    for name, j in joints.items():
        if name is None:
            raise URDFError("a <joint> has no name", where)
        p, c = j.find("parent"), j.find("child")
        if p is None or c is None or p.get("link") is None or c.get("link") is None:
            raise URDFError(f"joint {name!r} lacks <parent link> or <child link>", where)
        child = c.get("link")
        if child in parent_of:
            raise URDFError(f"link {child!r} has two parent joints", where)
        for link in (p.get("link"), child):
            if link not in links:
                raise URDFError(f"joint {name!r} refers to unknown link {link!r}", where)
        parent_of[child] = p.get("link")
        joint_of_child[child] = name
    roots = [link for link in links if link not in parent_of]
    if len(roots) != 1:
        raise URDFError(f"expected one root link, found {roots}", where)
    return Tree(joints, links, parent_of, joint_of_child, where)


def actuated_joints(tree: Tree) -> list[str]:
    """Actuated joints that do not mimic another, in URDF order."""
    return [
        n
        for n, j in tree.joints.items()
        if j.get("type") in ACTUATED_TYPES and j.find("mimic") is None
    ]


def check_lock(tree: Tree, lock: Mapping[str, float] | None) -> dict[str, float]:
    """The ``lock`` values as floats, checked against the joints and their limits.

    Raises:
        InvalidInputError: A value that is not a finite number.
        UnknownJointError: A joint that is not actuated.
        JointLimitViolation: A value outside the joint's limits.
    """
    out = dict(lock or {})
    for name, value in out.items():
        try:
            out[name] = float(value)
        except (TypeError, ValueError):
            raise InvalidInputError(
                f"lock value of joint {name!r} is not a number: {value!r}"
            ) from None
        if not math.isfinite(out[name]):
            raise InvalidInputError(f"lock value of joint {name!r} is not finite: {value!r}")
    all_actuated = actuated_joints(tree)
    joints = tree.joints
    for name in out:
        if name not in all_actuated:
            raise UnknownJointError(name, all_actuated)
        lim = joints[name].find("limit")
        if joints[name].get("type") != "continuous" and lim is not None:
            lo = float_attr(lim, "lower", -math.inf, f"joint {name!r}")
            hi = float_attr(lim, "upper", math.inf, f"joint {name!r}")
            if not lo <= out[name] <= hi:
                raise JointLimitViolation(name, out[name], lo, hi, "lock")
    return out


def serial_chain(tree: Tree, lock: Mapping[str, float]) -> tuple[list[str], dict[str, str]]:
    """The actuated, unlocked joints base to tip, and each one's child link.

    Raises:
        URDFError: An unknown or floating/planar joint type, no actuated
            joint, or actuated joints on different branches.
    """
    where, joints = tree.where, tree.joints
    for name, j in joints.items():
        if j.get("type") not in ACTUATED_TYPES + ("fixed", "floating", "planar"):
            raise URDFError(f"joint {name!r} has unknown type {j.get('type')!r}", where)
        if j.get("type") in ("floating", "planar"):
            raise URDFError(
                f"joint {name!r} is {j.get('type')}: ptpopt handles fixed-base arms", where
            )
    actuated = [n for n in actuated_joints(tree) if n not in lock]
    if not actuated:
        raise URDFError("no actuated (revolute, continuous, prismatic) joints", where)
    child_link = {n: joints[n].find("child").get("link") for n in actuated}
    actuated.sort(key=lambda n: tree.depth(child_link[n]))
    for prev, nxt in zip(actuated, actuated[1:]):
        if prev not in tree.ancestors(child_link[nxt]):
            raise URDFError(
                f"not a serial chain: actuated joints {prev!r} and {nxt!r} are on "
                "different branches (lock one of them with lock={...})",
                where,
            )
    return actuated, child_link


def freeze_locked(tree: Tree, lock: Mapping[str, float]) -> None:
    """Turn locked joints into fixed joints, with the joints that mimic them.

    E.g. a gripper's second finger follows the first.
    """
    where = tree.where
    for name, value in lock.items():
        freeze_joint(tree.joints[name], float(value), where)
    for j in tree.joints.values():
        m = j.find("mimic")
        if m is not None and m.get("joint") in lock:
            value = float_attr(m, "multiplier", 1.0, where) * float(lock[m.get("joint")])
            value += float_attr(m, "offset", 0.0, where)
            j.remove(m)
            freeze_joint(j, value, where)


def freeze_joint(joint: Any, value: float, where: str) -> None:
    """Turn a joint into a fixed joint at position ``value``."""
    origin = joint.find("origin")
    if origin is None:
        origin = etree.SubElement(joint, "origin")
    xyz = vec(origin, "xyz", "0 0 0", where)
    rpy = vec(origin, "rpy", "0 0 0", where)
    axis = vec(joint.find("axis"), "xyz", "1 0 0", where)
    axis = axis / np.linalg.norm(axis)
    R0 = pin.rpy.rpyToMatrix(*rpy)
    if joint.get("type") == "prismatic":
        xyz = xyz + R0 @ axis * value
        R = R0
    else:
        R = R0 @ pin.AngleAxis(value, axis).matrix()
    origin.set("xyz", " ".join(num(x) for x in xyz))
    origin.set("rpy", " ".join(num(x) for x in pin.rpy.matrixToRpy(R)))
    joint.set("type", "fixed")
    for tag in ("limit", "axis", "dynamics", "safety_controller", "calibration"):
        for el in joint.findall(tag):
            joint.remove(el)

def unlimit_continuous(joints: Mapping[str, Any], actuated: Sequence[str]) -> None:
    """Continuous joints become revolute joints without position limits."""
    for jname in actuated:
        j = joints[jname]
        if j.get("type") == "continuous":
            j.set("type", "revolute")
            lim = j.find("limit")
            if lim is None:
                lim = etree.SubElement(j, "limit")
            lim.set("lower", "-1e10")
            lim.set("upper", "1e10")
            lim.set("effort", lim.get("effort", "1e10"))
            lim.set("velocity", lim.get("velocity", "1e10"))


def end_effector(tree: Tree, tip_link: str) -> str:
    """The link reported as end effector: the tip link, followed through fixed joints."""
    ee = tip_link
    while True:
        kids = [tree.joint_of_child[c] for c, p in tree.parent_of.items() if p == ee]
        fixed = [k for k in kids if tree.joints[k].get("type") == "fixed"]
        if len(kids) != 1 or len(fixed) != 1:
            break
        ee = tree.joints[fixed[0]].find("child").get("link")
    return ee


def detect_plane(joints: Mapping[str, Any], actuated: Sequence[str]) -> tuple[int, int] | None:
    """Axes of the plane of a planar arm: all revolute axes along one base axis.

    Only arms whose joints have no rotation in their origins and share one
    axis along x, y or z are recognised.
    """
    axes = set()
    for jname in actuated:
        j = joints[jname]
        if j.get("type") not in ("revolute", "continuous"):
            return None
        origin = j.find("origin")
        if origin is not None and np.any(vec(origin, "rpy", "0 0 0", jname) != 0):
            return None
        axis = vec(j.find("axis"), "xyz", "1 0 0", jname)
        nz = np.flatnonzero(np.abs(axis) > 1e-12)
        if len(nz) != 1:
            return None
        axes.add(int(nz[0]))
    if len(axes) != 1:
        return None
    normal = axes.pop()
    rest = [k for k in range(3) if k != normal]
    return (rest[0], rest[1])
