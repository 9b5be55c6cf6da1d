"""URDF reading for the robot model: parse, validate, find the serial chain, lock joints.

Everything here works on the ``lxml`` tree of a URDF, before Pinocchio sees
it; :func:`ptpopt.model.loader.load_robot` calls these steps in order.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin
from lxml import etree

from ..exceptions import InvalidInputError, JointLimitViolation, UnknownJointError, URDFError

ACTUATED_TYPES = ("revolute", "continuous", "prismatic")

GRIPPER_NAME = re.compile(r"finger|gripper|jaw|claw|hand|thumb|knuckle|grasp|pinch", re.IGNORECASE)
"""Joint names that read like a gripper or a finger (see :func:`is_gripper_like`)."""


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

    def root_path(self, link: str) -> list[str]:
        """The joints from the root down to ``link``, in order."""
        out = []
        while link in self.parent_of:
            out.append(self.joint_of_child[link])
            link = self.parent_of[link]
        return out[::-1]

    def child_joints(self, link: str) -> list[str]:
        """The joints whose parent is ``link``, in URDF order."""
        return [n for n, j in self.joints.items() if j.find("parent").get("link") == link]

    def subtree(self, link: str) -> list[str]:
        """``link`` and every link below it, depth first."""
        out, todo = [], [link]
        while todo:
            here = todo.pop()
            out.append(here)
            todo.extend(
                self.joints[j].find("child").get("link") for j in self.child_joints(here)[::-1]
            )
        return out

    def child(self, joint: str) -> str:
        """The child link of ``joint``."""
        return self.joints[joint].find("child").get("link")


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
    check_types(tree, None)
    actuated = [n for n in actuated_joints(tree) if n not in lock]
    if not actuated:
        raise URDFError("no actuated (revolute, continuous, prismatic) joints", where)
    child_link = {n: joints[n].find("child").get("link") for n in actuated}
    actuated.sort(key=lambda n: tree.depth(child_link[n]))
    for prev, nxt in zip(actuated, actuated[1:]):
        if prev not in tree.ancestors(child_link[nxt]):
            root = [n for n in tree.links if n not in tree.parent_of][0]
            raise URDFError(
                f"not a serial chain: actuated joints {prev!r} and {nxt!r} are on "
                "different branches (pick the arm with chain=(BASE, TIP) / --chain "
                f"BASE:TIP, or lock joints with lock={{...}}); base {root!r}, "
                f"{_tips_text(tree, root)}",
                where,
            )
    return actuated, child_link


MASSLESS_HINT = "allow_massless=True / --allow-massless"
"""How to load a URDF anyway whose moving links carry geometry but no mass."""


def check_masses(root: Any, tree: Tree, first_joint: str, allow_massless: bool = False) -> None:
    """Refuse a URDF whose moving links lack the mass the dynamics need.

    The moving links are the child of ``first_joint`` (the robot's first
    joint, base side) and every link below it: their motion depends on an
    actuated joint. A moving link that carries ``<visual>`` or
    ``<collision>`` geometry but has no ``<inertial>`` is a body whose mass
    was left out (e.g. MoveIt's ``panda.urdf``, which has meshes only); its
    energy would come from the rotors alone. Links without geometry and
    without ``<inertial>`` (tool frames, flanges, TCPs) are fine, and so is
    an ``<inertial>`` of mass 0.

    Raises:
        URDFError: The moving links have no mass at all (even with
            ``allow_massless``), or, unless ``allow_massless``, moving links
            with geometry but no ``<inertial>`` (named).
    """
    moving = set(tree.subtree(tree.child(first_joint)))
    links = [el for el in root.findall("link") if el.get("name") in moving]
    total = sum(
        float_attr(el.find("inertial/mass"), "value", 0.0, f"link {el.get('name')!r}")
        for el in links
        if el.find("inertial/mass") is not None
    )
    if total <= 0:
        raise URDFError(
            f"the links that move with joint {first_joint!r} have no mass at all "
            "(no <inertial> with a mass > 0): the dynamics would be the rotors' alone; "
            "add <inertial> (mass, origin, inertia) to the links",
            tree.where,
        )
    missing = [
        el.get("name")
        for el in links
        if el.find("inertial") is None
        and (el.find("visual") is not None or el.find("collision") is not None)
    ]
    if missing and not allow_massless:
        raise URDFError(
            f"moving link(s) with geometry but no <inertial>: {', '.join(missing)}; "
            "their mass and inertia would be missing from the energy. Add <inertial> "
            f"to them, or accept them as massless with {MASSLESS_HINT}",
            tree.where,
        )


def check_types(tree: Tree, off_chain: Sequence[str] | None) -> None:
    """Known joint types only, and no floating or planar joint in the arm.

    Args:
        tree: The URDF's tree.
        off_chain: ``None`` (no chain selected: no floating or planar joint
            anywhere) or the joints not on the selected chain, whose floating
            or planar joints become fixed (at identity).

    Raises:
        URDFError: An unknown type, or a floating/planar joint in the arm.
    """
    for name, j in tree.joints.items():
        kind = j.get("type")
        if kind not in ACTUATED_TYPES + ("fixed", "floating", "planar"):
            raise URDFError(f"joint {name!r} has unknown type {kind!r}", tree.where)
        if kind in ("floating", "planar"):
            if off_chain is not None and name in off_chain:
                j.set("type", "fixed")
                continue
            raise URDFError(f"joint {name!r} is {kind}: ptpopt handles fixed-base arms", tree.where)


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


# ---------------------------------------------------------------- chain selection


@dataclass
class Chain:
    """The arm chosen inside a URDF, and what happens to the rest of it.

    Attributes:
        base: The link the arm is mounted on (fixed to the world).
        tip: The link at the arm's end (the end effector).
        joints: The actuated joints on the path ``base`` -> ``tip`` that the
            robot keeps, base to tip.
        locked: Every other actuated joint, with its value: the ``lock``
            values, else 0 (clipped into the joint's limits).
        gripper: The joints of ``locked`` locked by the gripper rule.
        load: Links that move with the chain but are not on its path (side
            branches, what hangs below the tip): carried as rigid load.
        world: Links fixed to the world: upstream of ``base``, branches off
            it, ``base`` itself.
    """

    base: str
    tip: str
    joints: list[str]
    locked: dict[str, float]
    gripper: list[str]
    load: list[str]
    world: list[str]


def mimic_followers(tree: Tree, joint: str) -> list[str]:
    """Joints that mimic ``joint``."""
    return [
        n
        for n, j in tree.joints.items()
        if j.find("mimic") is not None and j.find("mimic").get("joint") == joint
    ]


def is_gripper_like(tree: Tree, joint: str) -> bool:
    """Whether an end joint looks like a gripper's or a finger's, not an arm's.

    Named like one (:data:`GRIPPER_NAME`: finger, gripper, jaw, claw, hand,
    thumb, knuckle, grasp, pinch), or followed by a mimic joint (the second
    finger of a parallel gripper), or a prismatic joint with a prismatic or
    mimic sibling (two fingers). A lone prismatic end joint, e.g. the z axis
    of a gantry, is an arm joint.
    """
    j = tree.joints[joint]
    if GRIPPER_NAME.search(joint) or mimic_followers(tree, joint):
        return True
    if j.get("type") != "prismatic":
        return False
    parent = j.find("parent").get("link")
    siblings = [s for s in tree.child_joints(parent) if s != joint]
    return any(
        tree.joints[s].get("type") == "prismatic" or tree.joints[s].find("mimic") is not None
        for s in siblings
    )


def gripper_joints(tree: Tree, joints: Sequence[str], free: Sequence[str]) -> list[str]:
    """The end joints of ``joints`` (base to tip) locked by the gripper rule.

    From the tip inwards, while the last remaining joint is gripper-like
    (:func:`is_gripper_like`) and not in ``free``. Everything below it is
    then locked, so its subtree carries no further actuated joint.
    """
    out: list[str] = []
    for name in reversed(joints):
        if name in free or not is_gripper_like(tree, name):
            break
        out.append(name)
    return out[::-1]


def lock_value(tree: Tree, joint: str) -> float:
    """Where a joint nobody asked about is locked: 0, clipped into its limits."""
    j = tree.joints[joint]
    lim = j.find("limit")
    if j.get("type") == "continuous" or lim is None:
        return 0.0
    lo = float_attr(lim, "lower", -math.inf, f"joint {joint!r}")
    hi = float_attr(lim, "upper", math.inf, f"joint {joint!r}")
    return float(min(max(0.0, lo), hi)) if lo <= hi else 0.0


def candidate_tips(tree: Tree, base: str) -> list[str]:
    """Links below ``base`` that end an arm: the child of an actuated arm joint
    (not gripper-like) below which no further actuated arm joint follows."""
    below = set(tree.subtree(base)) - {base}
    arm = [
        n for n in actuated_joints(tree) if tree.child(n) in below and not is_gripper_like(tree, n)
    ]
    out = []
    for n in arm:
        sub = set(tree.subtree(tree.child(n)))
        if not any(tree.child(m) in sub for m in arm if m != n):
            out.append(tree.child(n))
    return out


def _tips_text(tree: Tree, base: str) -> str:
    tips = candidate_tips(tree, base) if base in tree.links else []
    if not tips:
        root = [n for n in tree.links if n not in tree.parent_of][0]
        tips = candidate_tips(tree, root) if base != root else []
        if not tips:
            return f"no actuated arm joint below {base!r}"
        return f"no actuated arm joint below {base!r}; candidate tips below {root!r}: " + ", ".join(
            tips[:20]
        )
    more = f" (+{len(tips) - 20} more)" if len(tips) > 20 else ""
    return "candidate tips: " + ", ".join(tips[:20]) + more


def _check_link(tree: Tree, link: str, role: str, base: str | None) -> None:
    if link in tree.links:
        return
    import difflib

    near = difflib.get_close_matches(link, tree.links, n=5, cutoff=0.5)
    hint = f"; did you mean {', '.join(near)}?" if near else ""
    root = [n for n in tree.links if n not in tree.parent_of][0]
    tips = _tips_text(tree, base if base in tree.links else root)
    raise URDFError(
        f"chain {role} link {link!r} is not a link of the URDF{hint}; {tips}", tree.where
    )


def select_chain(
    tree: Tree,
    base: str,
    tip: str,
    lock: Mapping[str, float],
    free: Sequence[str] = (),
) -> Chain:
    """The arm ``base`` -> ``tip`` of a URDF: its joints, the locked rest, the load.

    Args:
        tree: The URDF's tree.
        base: The link the arm is mounted on.
        tip: The link at its end.
        lock: Checked lock values (:func:`check_lock`); they win over the
            defaults, also for joints of the chain (which then leave it).
        free: Gripper-like end joints to keep (see :func:`gripper_joints`).

    Raises:
        URDFError: An unknown link, a tip not downstream of the base, a
            chain without actuated joints (each naming the candidate tips).
        UnknownJointError: A ``free`` joint that is not on the chain.
    """
    _check_link(tree, base, "base", None)
    _check_link(tree, tip, "tip", base)
    full = tree.root_path(tip)
    upstream = tree.root_path(base)
    if tip == base or full[: len(upstream)] != upstream:
        raise URDFError(
            f"chain tip {tip!r} is not downstream of base {base!r}; {_tips_text(tree, base)}",
            tree.where,
        )
    path = full[len(upstream) :]
    actuated = actuated_joints(tree)
    on_path = [n for n in path if n in set(actuated)]
    for name in free:
        if name not in on_path:
            raise UnknownJointError(name, on_path)
    kept = [n for n in on_path if n not in lock]
    gripper = gripper_joints(tree, kept, free)
    kept = kept[: len(kept) - len(gripper)]
    if not kept:
        what = (
            f"actuated joints {', '.join(on_path)} are all locked"
            if on_path
            else "no actuated joint"
        )
        raise URDFError(
            f"chain {base!r} -> {tip!r} has {what} (path: {', '.join(path)}); "
            f"{_tips_text(tree, base)}",
            tree.where,
        )
    locked = {
        n: float(lock[n]) if n in lock else lock_value(tree, n) for n in actuated if n not in kept
    }
    moving = set(tree.subtree(tree.child(kept[0])))
    path_links = {tree.child(n) for n in path} | {base}
    load = [link for link in tree.links if link in moving and link not in path_links]
    world = [link for link in tree.links if link not in moving]
    return Chain(base, tip, kept, locked, gripper, load, world)


def world_rotation(tree: Tree, link: str) -> np.ndarray:
    """Rotation world <- ``link`` through fixed joints (after :func:`freeze_locked`)."""
    return world_pose(tree, link).rotation


def world_pose(tree: Tree, link: str) -> Any:
    """Placement (``pin.SE3``) of ``link`` in the root frame, all joints on the way fixed."""
    pose = pin.SE3.Identity()
    for name in tree.root_path(link):
        j = tree.joints[name]
        if j.get("type") != "fixed":
            raise URDFError(f"joint {name!r} upstream of the chain's base is not fixed", tree.where)
        pose = pose * joint_origin(j, tree.where)
    return pose


def joint_origin(joint: Any, where: str) -> Any:
    """The ``<origin>`` of a joint as ``pin.SE3``."""
    origin = joint.find("origin")
    xyz = vec(origin, "xyz", "0 0 0", where)
    rpy = vec(origin, "rpy", "0 0 0", where)
    return pin.SE3(pin.rpy.rpyToMatrix(*rpy), xyz)


def reroot(tree: Tree, root: Any, base: str) -> Tree:
    """Make ``base`` the root: reverse the (fixed) joints between it and the old root.

    Links keep their frames (inertias, visuals and collisions are given in
    them); a reversed joint's origin is the inverse of the original one.

    Raises:
        URDFError: A joint on the way is not fixed (e.g. a mimic joint of a
            chain joint upstream of the base).
    """
    for name in tree.root_path(base):
        j = tree.joints[name]
        if j.get("type") != "fixed":
            raise URDFError(
                f"joint {name!r} upstream of the chain's base {base!r} still moves "
                "(a mimic joint of a chain joint?); it cannot be fixed to the world",
                tree.where,
            )
        inv = joint_origin(j, tree.where).inverse()
        origin = j.find("origin")
        if origin is None:
            origin = etree.SubElement(j, "origin")
        origin.set("xyz", " ".join(num(x) for x in inv.translation))
        origin.set("rpy", " ".join(num(x) for x in pin.rpy.matrixToRpy(inv.rotation)))
        p, c = j.find("parent"), j.find("child")
        parent, child = p.get("link"), c.get("link")
        p.set("link", child)
        c.set("link", parent)
    return read_tree(root, tree.where)
