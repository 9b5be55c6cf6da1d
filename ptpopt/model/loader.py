"""Loading a robot: a URDF serial arm with its drives, its dynamics by Pinocchio.

:func:`load_robot` reads a URDF (a path or a bundled name), reads the drive
data (see :mod:`ptpopt.model.drives`), and builds a Pinocchio model that
includes every motor rotor exactly:

* the rotor of joint ``j`` sits on the *parent* link of ``j``, coaxial with
  ``j``, and turns at ``kr`` times the joint speed;
* it has only its axial inertia ``Im`` (motor data sheets give no other).

The rotors are folded into the rotor-free model (:func:`~ptpopt.model.rotors.fold_rotors`): an
axial inertia ``kr Im`` on the joint's body, ``(1 - kr) Im`` on its parent's
and an armature ``kr (kr - 1) Im``, which gives the same Lagrangian, hence
the same dynamics, as each rotor as a body of its own on a mimic joint, at
the cost of a model without rotor joints. This reproduces the paper's inertia
matrix (eqs. 4-6) exactly, including the terms ``Im2`` in ``m11`` and
``kr2 Im2`` in ``m12`` that come from motor 2 riding on link 1.
``rotor_model="armature"`` instead adds only the reflected
inertia ``kr^2 Im`` to the diagonal (Pinocchio's ``model.armature``), the
usual approximation; it misses exactly those coupling terms, which for the
paper's arm is ``Im2 = 6e-7`` kg m^2 in ``m11`` and ``kr2 Im2 = 7.2e-5``
kg m^2 in ``m12`` (about 0.02 % of ``m12``).

The rotor terms are generated from the drive data; the user never writes
them. Continuous joints are treated as revolute joints without
position limits, so that ``q`` has one coordinate per joint.

With ``chain=(BASE, TIP)`` the arm is picked out of any URDF (a mobile
manipulator, a dual-arm robot, a humanoid): the actuated joints on the
path BASE -> TIP are the robot's joints; every other actuated joint is
locked (at its ``lock`` value, else at 0 clipped into its limits);
links rigidly attached to the chain (a gripper, a camera, the other
joints of a hand) are carried as load; everything upstream of BASE is
fixed to the world. The model's base frame is BASE's: gravity, given
in the URDF's root (world) frame, is expressed in it, and so are link
positions and obstacles.

The gripper rule: gripper-like joints (named like a finger, gripper,
jaw, claw, hand, thumb; followed by a mimic joint; two prismatic
fingers) at the end of the chain (nothing actuated below them) are
locked, with or without ``chain=``; ``free=`` keeps them.
"""

from __future__ import annotations

import contextlib
import copy
import dataclasses
import math
import os
import re
import sys
import tempfile
import warnings
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np
import pinocchio as pin
from lxml import etree

from ..exceptions import (
    DriveError,
    InvalidInputError,
    JerkLimitWarning,
    UnknownJointError,
    URDFError,
)
from .drives import Drive, collect_drives
from .library import arm_spec, bundled_robots, robots_dir
from .moveit import JointLimits, read_limits
from .packages import search_folders
from .robot import Robot, readonly, with_acceleration_limits, without_friction
from .rotors import ROTOR_SUFFIX, fold_rotors
from .urdf import (
    Chain,
    Tree,
    check_lock,
    check_masses,
    check_types,
    detect_plane,
    end_effector,
    float_attr,
    freeze_locked,
    gripper_joints,
    lock_value,
    read_tree,
    reroot,
    select_chain,
    serial_chain,
    unlimit_continuous,
    world_pose,
)
from .xacro_files import expand_xacro, is_xacro


def jerk_warning(joints: Sequence[str]) -> str:
    """The one-line warning about jerk limits of ``joints``."""
    return (
        f"jerk limits of {', '.join(joints)} are not honoured: ptpopt's accelerations are "
        "piecewise constant (unbounded jerk); each result reports its largest acceleration "
        "step (peak_accel_step_ref / peak_accel_step_opt)"
    )


STANDARD_GRAVITY = 9.81
"""Magnitude of gravity in [m/s^2] used by ``gravity=True``."""


@contextlib.contextmanager
def _captured_stderr() -> Iterator[list[str]]:
    """Capture what C++ code writes to file descriptor 2 (urdfdom's errors)."""
    out: list[str] = []
    try:
        fd = sys.stderr.fileno()
    except (AttributeError, ValueError, OSError):  # pragma: no cover
        yield out
        return
    sys.stderr.flush()
    saved = os.dup(fd)
    with tempfile.TemporaryFile(mode="w+b") as tmp:
        os.dup2(tmp.fileno(), fd)
        try:
            yield out
        finally:
            os.dup2(saved, fd)
            os.close(saved)
            tmp.seek(0)
            out.append(tmp.read().decode("utf-8", "replace"))


def load_robot(
    name_or_path: str | os.PathLike[str],
    *,
    gravity: bool | Sequence[float] = True,
    drives: str | os.PathLike[str] | Mapping[str, Drive | Mapping[str, Any]] | None = None,
    default_drive: Drive | Mapping[str, Any] | None = None,
    rotor_model: str = "exact",
    lock: Mapping[str, float] | None = None,
    chain: tuple[str, str] | str | None = None,
    free: Sequence[str] = (),
    srdf: str | os.PathLike[str] | None = None,
    joint_limits: str | os.PathLike[str] | None = None,
    xacro_args: Mapping[str, Any] | None = None,
    package_path: Sequence[str | os.PathLike[str]] = (),
    allow_massless: bool = False,
    collision_srdf: str | os.PathLike[str] | None = None,
    friction: bool = True,
    acceleration_limits: float | Sequence[float] | Mapping[str, float] | None = None,
    effort_limits: bool = True,
) -> Robot:
    """Load a serial arm from a URDF (or ``.xacro``) file or a bundled name.

    ``chain=`` and the gripper rule: see the module docstring.

    Args:
        name_or_path: A bundled robot name (see :func:`bundled_robots`, e.g.
            ``"planar_2r"``) or the path of a URDF file, or of a xacro file
            (``*.xacro``, expanded with the ``xacro`` package, see
            :mod:`ptpopt.model.xacro_files`).
        gravity: ``True`` for ``[0, 0, -9.81]`` m/s^2 in the base frame,
            ``False`` for none, or an explicit 3-vector in [m/s^2] for arms
            mounted other ways.
        drives: Drive data that overrides what the URDF holds: the path of a
            TOML sidecar file (see :mod:`ptpopt.model.drives`) or a mapping from
            joint name to :class:`Drive` or to a mapping of drive fields
            (``None``: a bundled name's own sidecar).
        default_drive: Opt-in fallback for actuated joints with no drive data.
            Without it (and without a ``[defaults]`` table in the sidecar) a
            joint with no drive data is an error.
        rotor_model: ``"exact"`` (rotors exact, the paper's model) or
            ``"armature"`` (reflected inertia on the diagonal only).
        lock: Actuated joints to lock at a fixed position in [rad], e.g.
            grippers. Locked joints become fixed joints, are not part of
            ``joint_names``, and carry no rotor model.
        chain: ``(BASE_LINK, TIP_LINK)`` (or ``"BASE_LINK:TIP_LINK"``):
            the arm to pick out of the URDF, see above.
        free: Gripper-like end joints to keep (the gripper rule locks joints named like
            a finger, gripper, jaw, claw, hand, thumb, followed by a mimic joint, or two
            prismatic fingers, at the end of the chain, with or without ``chain=``).
        srdf: An SRDF whose ``<rotor_params>`` (Pinocchio's
            ``loadRotorParameters`` format) give rotor inertias and gear
            ratios; merged with the URDF's drive data by the rules of
            :mod:`ptpopt.model.drives` (a disagreement is an error).
        joint_limits: A MoveIt ``joint_limits.yaml`` whose ``max_velocity``
            narrows a joint's speed limit and whose ``max_acceleration``
            sets its acceleration limit (the stricter wins, see
            :mod:`ptpopt.model.moveit`).
        xacro_args: ``$(arg NAME)`` values of a xacro file.
        package_path: Folders searched first for ``$(find PKG)`` and the
            meshes' ``package://PKG`` (see :mod:`ptpopt.model.packages`).
        allow_massless: Accept massless moving links (:func:`ptpopt.model.urdf.check_masses`).
        collision_srdf: A MoveIt SRDF, its ``<disable_collisions>`` for collision checks.
        friction: ``False``: every drive's friction 0 (what a frictionless model claims).
        acceleration_limits: [rad/s^2], see :func:`with_acceleration_limits`
            (with a joint limits file the stricter wins).
        effort_limits: Enforce the URDF's ``<limit effort>`` (:attr:`Robot.effort_limit`);
            ``False`` reads but ignores it.

    Returns:
        The :class:`Robot`.

    Raises:
        URDFError: File not found, malformed XML, not a serial chain, a
            Pinocchio failure, moving links without mass; with ``chain=``:
            an unknown link, a tip not downstream of the base, a chain
            without actuated joints (the message lists the candidate tips).
        DriveError: Missing or non-physical drive data, or two drive data
            sources that disagree.
        UnknownJointError: ``drives``, ``lock`` or ``srdf`` names a joint
            the URDF does not have (a joint limits file's are skipped).
        InvalidInputError: Bad ``gravity``, ``rotor_model``, joint limits
            file, ``xacro_args``, ``package_path`` or ``acceleration_limits``.
    """
    if rotor_model not in ("exact", "armature"):
        raise InvalidInputError(f"rotor_model must be 'exact' or 'armature', got {rotor_model!r}")
    path, sidecar, default_lock, name = _resolve(name_or_path)
    drives = sidecar if drives is None else drives
    lock = default_lock if lock is None else lock
    root = _read_root(path, xacro_args, package_path, collision_srdf)
    selection = _chain_arg(chain), tuple(free or ())
    options = (gravity, drives, default_drive, rotor_model, lock, selection, (srdf, joint_limits))
    robot = _build(root, str(path), path, *options, allow_massless=allow_massless)
    given = dict(chain=chain, free=tuple(free or ()), srdf=srdf, joint_limits=joint_limits,
                 xacro_args=xacro_args, package_path=tuple(package_path or ()),
                 allow_massless=allow_massless, collision_srdf=collision_srdf,
                 effort_limits=effort_limits)  # fmt: skip
    return _finish(robot, given, acceleration_limits, friction, name)


def _finish(
    robot: Robot, given: Mapping[str, Any], accel: Any, friction: bool, name: str | None
) -> Robot:
    """``robot`` with its load options, limits, friction switch and name (:func:`load_robot`)."""
    robot = dataclasses.replace(
        robot,
        # effort_limits is kept even when False: a worker must not fall back to the default
        load_options={k: v for k, v in given.items() if v or k == "effort_limits"},
        effort_limit=robot.urdf_effort if given["effort_limits"] else None,
    )
    robot = with_acceleration_limits(robot, accel)
    if robot.jerk_limited:
        warnings.warn(jerk_warning(robot.jerk_limited), JerkLimitWarning, stacklevel=3)
    if not friction:
        robot = dataclasses.replace(robot, drives=without_friction(robot.drives))
    return robot if name is None else dataclasses.replace(robot, name=name)


_NAMESPACE_HINTS = {
    "drake": 'xmlns:drake="http://drake.mit.edu"',
    "ptpopt": 'xmlns:ptpopt="urn:ptpopt:drive"',
    "xacro": 'xmlns:xacro="http://www.ros.org/wiki/xacro"',
}


SDFORMAT_HINT = (
    "SDFormat (<sdf>) is not read: ptpopt reads URDF. Convert the model to URDF first "
    "(there is no official converter: gz sdf -p goes the other way, URDF to SDFormat; "
    "pysdf's sdf2urdf.py model.sdf model.urdf writes one; sdformat_urdf parses SDFormat "
    "inside ROS 2 but writes no file) and check the result, or use the robot's URDF if "
    "its package ships one"
)
"""The message for a ``.sdf`` file: what to do instead."""


def _read_root(
    path: Path,
    xacro_args: Mapping[str, Any] | None,
    package_path: Sequence[Any],
    collision_srdf: Any = None,
) -> Any:
    """The ``<robot>`` element of a URDF file, or of a xacro file's expansion.

    ``collision_srdf`` is checked here too: an SRDF (``<robot>``) that can be read.
    """
    if collision_srdf is not None:
        srdf = _read_xml(os.fspath(collision_srdf))
        if srdf.tag != "robot":
            raise URDFError(
                f"root element is <{srdf.tag}>, expected an SRDF's <robot>",
                os.fspath(collision_srdf),
            )
    where = str(path)
    xacro = is_xacro(path)
    if not xacro and xacro_args:
        raise InvalidInputError(
            f"xacro_args / --xacro-arg apply to .xacro files only, not to {where}"
        )
    search_folders(package_path)  # each a folder (the meshes' package:// look there)
    root = _read_xml(where, expand_xacro(path, xacro_args, package_path) if xacro else None)
    if root.tag == "sdf":
        raise URDFError(SDFORMAT_HINT, where)
    if root.tag != "robot":
        raise URDFError(f"root element is <{root.tag}>, expected <robot>", where)
    return root


def _read_xml(where: str, text: str | None = None) -> Any:
    """The root element of the XML file ``where`` (or of ``text``, read from it).

    Raises:
        URDFError: The file cannot be read or is not XML (with a hint for an
            undeclared ``drake:``, ``ptpopt:`` or ``xacro:`` prefix).
    """
    parser = etree.XMLParser(remove_comments=True)
    try:
        if text is not None:
            return etree.fromstring(text.encode("utf-8"), parser)
        return etree.parse(where, parser).getroot()
    except OSError as err:
        raise URDFError(f"cannot read file: {err}", where) from None
    except etree.XMLSyntaxError as err:
        prefix = re.search(r"Namespace prefix (\w+)", str(err))
        hint = _NAMESPACE_HINTS.get(prefix.group(1), "") if prefix else ""
        hint = f" (declare it on <robot>: {hint})" if hint else ""
        raise URDFError(f"malformed XML: {err}{hint}", where) from None


def _chain_arg(chain: Any) -> tuple[str, str] | None:
    """``chain=`` as ``(BASE, TIP)``."""
    if chain is None:
        return None
    if isinstance(chain, str):
        parts = chain.split(":")
    else:
        try:
            parts = list(chain)
        except TypeError:
            parts = []
    if len(parts) != 2 or not all(isinstance(p, str) and p.strip() for p in parts):
        raise InvalidInputError(
            f"chain must be (BASE_LINK, TIP_LINK) or 'BASE_LINK:TIP_LINK', got {chain!r}"
        )
    return parts[0].strip(), parts[1].strip()


def _resolve(
    name_or_path: str | os.PathLike[str],
) -> tuple[Path, Path | None, Mapping[str, float] | None, str | None]:
    """URDF path, default sidecar, default locks and name of a robot argument."""
    text = os.fspath(name_or_path)
    local = robots_dir() / f"{text}.urdf"
    if os.sep not in text and local.is_file():
        sidecar = local.with_suffix("").with_suffix(".drives.toml")
        return local, sidecar if sidecar.is_file() else None, None, None
    spec = arm_spec(text) if os.sep not in text else None
    if spec is not None:
        return spec.urdf, spec.sidecar, dict(spec.lock), spec.name
    path = Path(text)
    bundled = bundled_robots()
    if path.is_file():
        return path, None, None, None
    if path.suffix.lower() in (".urdf", ".xml", ".xacro") or os.sep in text:
        raise URDFError("file not found", text)
    raise URDFError(
        f"{text!r} is neither a URDF file nor a bundled robot; bundled: {', '.join(bundled)}"
    )


def _limits(
    joints: Mapping[str, Any],
    actuated: Sequence[str],
    drives: Mapping[str, Drive],
    where: str,
    v_file: Mapping[str, float],
) -> tuple[list[float], list[float], list[float], list[float]]:
    """Speed limits (URDF, motor, joint limits file: the lowest wins), position and effort limits.

    The effort limit is the URDF's ``<limit effort>``; absent, or ``0`` (what
    many URDFs write for "not given"), it is ``inf``, never a zero limit.
    """
    vlim, lower, upper, effort = [], [], [], []
    for jname in actuated:
        j = joints[jname]
        lim = j.find("limit")
        d = drives[jname]
        urdf_v = math.inf
        if lim is not None and lim.get("velocity") is not None:
            urdf_v = float_attr(lim, "velocity", math.inf, f"joint {jname!r}")
            if urdf_v <= 0:  # some URDFs write 0 for "not specified"
                urdf_v = math.inf
        motor_v = d.motor_speed_limit / d.gear_ratio if d.motor_speed_limit else math.inf
        v = min(urdf_v, motor_v, v_file.get(jname, math.inf))
        if not (math.isfinite(v) and v > 0):
            raise DriveError(
                "no usable speed limit: give motor_speed_limit in the drive, "
                "<limit velocity> in the URDF or max_velocity in a joint limits file",
                jname,
            )
        vlim.append(v)
        e = math.inf
        if lim is not None and lim.get("effort") is not None:
            e = float_attr(lim, "effort", math.inf, f"joint {jname!r}")
            if not e > 0:  # 0 (or negative) means "not given"
                e = math.inf
        effort.append(e)
        if j.get("type") == "continuous":
            lower.append(-math.inf)
            upper.append(math.inf)
        else:
            if lim is None or lim.get("lower") is None or lim.get("upper") is None:
                raise URDFError(f"joint {jname!r} has no <limit lower upper>", where)
            lo = float_attr(lim, "lower", -math.inf, f"joint {jname!r}")
            hi = float_attr(lim, "upper", math.inf, f"joint {jname!r}")
            if not lo <= hi:
                raise URDFError(f"joint {jname!r}: lower limit {lo} > upper {hi}", where)
            lower.append(lo)
            upper.append(hi)
    return vlim, lower, upper, effort


def _pinocchio_model(
    xml: str,
    joints: Mapping[str, Any],
    actuated: Sequence[str],
    drives: Mapping[str, Drive],
    rotor_model: str,
    where: str,
) -> Any:
    """Pinocchio's model of the prepared URDF, checked joint by joint; armatures set."""
    with _captured_stderr() as log:
        try:
            model = pin.buildModelFromXML(xml, mimic=True)
        except (RuntimeError, ValueError) as err:
            model, error = None, err
    if model is None:
        detail = (
            " ".join(
                line.strip() for line in log[0].splitlines() if line.strip().startswith("Error:")
            )
            .replace("Error:", "")
            .strip()
        )
        raise URDFError(f"Pinocchio cannot build a model: {detail or error}", where) from None
    names = [
        model.names[i]
        for i in range(1, model.njoints)
        if model.joints[i].nv == 1 and not model.names[i].endswith(ROTOR_SUFFIX)
    ]
    if sorted(names) != sorted(actuated) or model.nv != len(actuated):
        raise URDFError(
            f"Pinocchio built joints {names} (nv={model.nv}), expected {actuated}", where
        )
    order = [model.joints[model.getJointId(n)].idx_v for n in actuated]
    if order != list(range(len(actuated))):
        raise URDFError(f"unexpected joint ordering in Pinocchio: {order}", where)
    for k, jname in enumerate(actuated):
        d = drives[jname]
        if rotor_model == "armature" or joints[jname].get("type") == "prismatic":
            model.armature[k] = d.reflected_inertia
    return model


def _build(
    root: Any,
    where: str,
    path: Path | None,
    gravity: Any,
    drives: Any,
    default_drive: Any,
    rotor_model: str,
    lock: Mapping[str, float] | None,
    selection: tuple[tuple[str, str] | None, tuple[str, ...]] = (None, ()),
    files: tuple[Any, Any] = (None, None),
    *,
    allow_massless: bool = False,
) -> Robot:
    """The :class:`Robot` of a parsed URDF: validate, lock, drives, limits, rotors, Pinocchio.

    ``files`` is ``(srdf, joint_limits)`` of :func:`load_robot`.
    """
    root = copy.deepcopy(root)
    tree = read_tree(root, where)
    lock = check_lock(tree, lock)
    chain, free = selection
    sel = _select(tree, lock, chain, free)
    actuated, lock = sel.joints, sel.locked
    check_masses(root, tree, actuated[0], allow_massless)
    freeze_locked(tree, lock)
    g_world = _gravity_vector(gravity)
    base_pose = None
    if chain is not None:
        pose = world_pose(tree, chain[0])
        base_pose = pose.homogeneous
        g_world = pose.rotation.T @ g_world
        tree = reroot(tree, root, chain[0])
    joints = tree.joints
    srdf, joint_limits = files
    drive_objs = collect_drives(root, actuated, lock, drives, default_drive, where, srdf)
    skipped: list[str] = []
    files_limits = (
        JointLimits({}, {}, ())
        if joint_limits is None
        else read_limits(joint_limits, list(joints), actuated, skipped)
    )
    vlim, lower, upper, effort = _limits(joints, actuated, drive_objs, where, files_limits.velocity)
    acc = [files_limits.acceleration.get(j, math.inf) for j in actuated]
    unlimit_continuous(joints, actuated)
    xml = etree.tostring(root, encoding="unicode")
    model = _pinocchio_model(xml, joints, actuated, drive_objs, rotor_model, where)
    if rotor_model == "exact":
        fold_rotors(model, joints, actuated, drive_objs)
    model.gravity.linear = g_world
    return Robot(
        name=root.get("name", "robot"),
        joint_names=tuple(actuated),
        drives=MappingProxyType(drive_objs),
        velocity_limit=readonly(vlim),
        lower=readonly(lower),
        upper=readonly(upper),
        gravity=readonly(model.gravity.linear),
        rotor_model=rotor_model,
        model=model,
        source=path,
        end_effector=sel.tip if chain else end_effector(tree, tree.child(actuated[-1])),
        locked=MappingProxyType({k: float(v) for k, v in lock.items()}),
        plane=detect_plane(joints, actuated),
        urdf_xml=xml,
        chain=chain,
        gripper_locked=tuple(sel.gripper),
        load_links=tuple(sel.load) if chain else (),
        world_links=tuple(sel.world) if chain else (),
        base_pose=None if base_pose is None else readonly(base_pose),
        notes=_skipped_note(joint_limits, skipped),
        acceleration_limit=readonly(acc) if any(map(math.isfinite, acc)) else None,
        urdf_effort=readonly(effort) if any(map(math.isfinite, effort)) else None,
        jerk_limited=files_limits.jerk,
    )


def _skipped_note(path: Any, skipped: Sequence[str]) -> tuple[str, ...]:
    """The note on the joint limits file's entries for joints the URDF does not have."""
    if not skipped:
        return ()
    return (
        f"joint limits file {os.fspath(path)}: skipped {len(skipped)} joint(s) the URDF "
        f"does not have: {', '.join(skipped)}",
    )


def _select(
    tree: Tree, lock: Mapping[str, float], chain: tuple[str, str] | None, free: Sequence[str]
) -> Chain:
    """The robot's joints and the locked ones: the chosen chain, or the URDF's serial chain.

    Both apply the gripper rule (:func:`ptpopt.model.urdf.gripper_joints`).
    """
    if chain is not None:
        ok = chain[0] in tree.links and chain[1] in tree.links
        path = set(tree.root_path(chain[1])) - set(tree.root_path(chain[0])) if ok else set()
        check_types(tree, [n for n in tree.joints if n not in path])
        return select_chain(tree, chain[0], chain[1], lock, free)
    actuated, _ = serial_chain(tree, lock)
    for name in free:
        if name not in actuated:
            raise UnknownJointError(name, actuated)
    gripper = gripper_joints(tree, actuated, free)
    if len(gripper) == len(actuated):
        raise URDFError(
            f"every actuated joint ({', '.join(actuated)}) is gripper-like and locked by "
            "the gripper rule; keep them with free=[...] / --free JOINT",
            tree.where,
        )
    locked = {**lock, **{g: lock_value(tree, g) for g in gripper}}
    kept = actuated[: len(actuated) - len(gripper)]
    return Chain("", "", kept, locked, gripper, [], [])


def _gravity_vector(gravity: Any) -> np.ndarray:
    if gravity is True:
        return np.array([0.0, 0.0, -STANDARD_GRAVITY])
    if gravity is False or gravity is None:
        return np.zeros(3)
    try:
        g = np.asarray(gravity, dtype=float)
    except (TypeError, ValueError):
        g = np.zeros(0)
    if g.shape != (3,) or not np.all(np.isfinite(g)):
        raise InvalidInputError(
            f"gravity must be True, False or a finite 3-vector, got {gravity!r}"
        )
    return g
