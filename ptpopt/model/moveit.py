"""MoveIt's ``joint_limits.yaml``: velocity and acceleration limits, jerk entries.

The file MoveIt's Setup Assistant writes (``config/joint_limits.yaml``; MoveIt
2's config packages may nest ``joint_limits:`` under
``robot_description_planning:``, which is read the same way)::

    default_velocity_scaling_factor: 0.1
    joint_limits:
      joint1:
        has_velocity_limits: true
        max_velocity: 2.0          # [rad/s] ([m/s] for a prismatic joint)
        has_acceleration_limits: false
        max_acceleration: 0

ptpopt uses ``max_velocity``: the **stricter** of it, the URDF's
``<limit velocity>`` and the motor's limit over the gear ratio wins: a file
can narrow a joint's speed limit but never raise it past what the URDF or
the drive allows. (MoveIt itself replaces the URDF's value.) As in MoveIt,
``max_velocity`` without ``has_velocity_limits`` counts as a limit, and
``has_velocity_limits: false`` leaves the joint untouched.

``max_acceleration`` (and ros2_control's ``max_deceleration``) follow the
same rule with ``has_acceleration_limits`` (``has_deceleration_limits``):
the joint's acceleration limit is the smallest of them and of
``load_robot(acceleration_limits=...)`` (ptpopt's laws are symmetric, so a
deceleration limit bounds the acceleration too). ``max_jerk`` is read only
to say that it is not honoured: ptpopt's accelerations are piecewise
constant (unbounded jerk); the joints with a jerk limit are returned so the
caller can warn. Effort and position entries and the scaling factors are
accepted and ignored (the URDF's ``<limit effort>`` and ``lower``/``upper``
are the ones used).
Entries of joints the URDF does not have (a gripper's fingers, another
arm's joints, in a file written for a larger setup) are skipped, as MoveIt
skips them, and named in a note (:attr:`ptpopt.Robot.notes`).
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, NamedTuple

from ..exceptions import InvalidInputError

KNOWN_KEYS = (
    "has_position_limits",
    "min_position",
    "max_position",
    "has_velocity_limits",
    "max_velocity",
    "has_acceleration_limits",
    "max_acceleration",
    "has_deceleration_limits",
    "max_deceleration",
    "has_jerk_limits",
    "max_jerk",
    "has_effort_limits",
    "max_effort",
    "angle_wraparound",
    "has_soft_limits",
    "k_position",
    "k_velocity",
    "soft_lower_limit",
    "soft_upper_limit",
)
"""Keys of a joint's entry (MoveIt's and ros2_control's joint limits); others are errors."""


def _load_yaml(path: Path) -> Any:
    try:
        import yaml
    except ImportError:  # pragma: no cover - PyYAML is a dependency
        raise InvalidInputError("joint limits files need PyYAML: pip install pyyaml") from None
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InvalidInputError(f"joint limits file not found: {path}") from None
    except (OSError, UnicodeDecodeError) as err:
        raise InvalidInputError(f"cannot read joint limits file {path}: {err}") from None
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as err:
        detail = " ".join(str(err).split())
        raise InvalidInputError(f"joint limits file {path} is not valid YAML: {detail}") from None


def _check_keys(entry: Any, jname: str, where: str) -> None:
    """A joint's entry must be a mapping of known keys."""
    if not isinstance(entry, Mapping):
        raise InvalidInputError(f"{where}: joint {jname!r} must map keys to values, got {entry!r}")
    unknown = sorted(str(k) for k in entry if k not in KNOWN_KEYS)
    if unknown:
        raise InvalidInputError(
            f"{where}: joint {jname!r}: unknown key(s) {', '.join(unknown)}; "
            f"known keys: {', '.join(KNOWN_KEYS)}"
        )


def _limit(entry: Mapping[str, Any], jname: str, where: str, kind: str, key: str) -> float | None:
    """The entry's ``key`` limit (``has_<kind>_limits`` rules), ``None`` when it sets none."""
    flag = f"has_{kind}_limits"
    has = entry.get(flag, key in entry)
    if not isinstance(has, bool):
        raise InvalidInputError(
            f"{where}: joint {jname!r}: {flag} must be true or false, got {has!r}"
        )
    if not has:
        return None
    if key not in entry:
        raise InvalidInputError(f"{where}: joint {jname!r}: {flag} is true but {key} is missing")
    value = entry[key]
    ok = isinstance(value, (int, float)) and not isinstance(value, bool)
    if not (ok and math.isfinite(value) and value > 0):
        raise InvalidInputError(
            f"{where}: joint {jname!r}: {key} must be a finite number > 0, got {value!r}"
        )
    return float(value)


def _max_velocity(entry: Any, jname: str, where: str) -> float | None:
    """The entry's velocity limit in [rad/s] or [m/s], ``None`` when it sets none."""
    _check_keys(entry, jname, where)
    return _limit(entry, jname, where, "velocity", "max_velocity")


class JointLimits(NamedTuple):
    """What a ``joint_limits.yaml`` sets for the robot's joints.

    Attributes:
        velocity: Joint -> ``max_velocity`` [rad/s] ([m/s] prismatic).
        acceleration: Joint -> the smaller of ``max_acceleration`` and
            ``max_deceleration`` [rad/s^2] ([m/s^2] prismatic).
        jerk: The joints whose entry sets a jerk limit (not honoured).
    """

    velocity: dict[str, float]
    acceleration: dict[str, float]
    jerk: tuple[str, ...]


def read_joint_limits(
    path: str | os.PathLike[str],
    joint_names: Sequence[str],
    actuated: Sequence[str],
    skipped: list[str] | None = None,
) -> dict[str, float]:
    """The velocity limits of a MoveIt ``joint_limits.yaml``, by joint.

    Args:
        path: The YAML file.
        joint_names: Every joint of the URDF.
        actuated: The robot's joints; entries of other joints of the URDF
            (locked ones, fixed ones, a gripper's) are ignored.
        skipped: If given, the names of the entries whose joint the URDF
            does not have are appended to it (they are skipped).

    Returns:
        Joint -> ``max_velocity`` in [rad/s] ([m/s] for prismatic joints), for
        the robot's joints whose entry sets a velocity limit
        (:func:`read_limits` returns the acceleration and jerk entries too).

    Raises:
        InvalidInputError: Missing file, bad YAML, no ``joint_limits``
            mapping, an unknown key, a bad ``has_*_limits`` flag or limit.
    """
    return read_limits(path, joint_names, actuated, skipped).velocity


def read_limits(
    path: str | os.PathLike[str],
    joint_names: Sequence[str],
    actuated: Sequence[str],
    skipped: list[str] | None = None,
) -> JointLimits:
    """The velocity and acceleration limits and the jerk entries of a ``joint_limits.yaml``.

    Arguments and errors as :func:`read_joint_limits`.
    """
    where = f"joint limits file {os.fspath(path)}"
    data = _load_yaml(Path(path))
    if isinstance(data, Mapping) and "joint_limits" not in data:
        # MoveIt 2's config packages nest it: robot_description_planning: joint_limits:
        data = data.get("robot_description_planning", data)
    limits = data.get("joint_limits") if isinstance(data, Mapping) else None
    if not isinstance(limits, Mapping):
        raise InvalidInputError(
            f"{where}: expected a top-level 'joint_limits:' mapping of joint names "
            "(MoveIt's joint_limits.yaml; or under 'robot_description_planning:')"
        )
    vel: dict[str, float] = {}
    acc: dict[str, float] = {}
    jerk: list[str] = []
    for jname, entry in limits.items():
        jname = str(jname)
        v = _max_velocity(entry, jname, where)
        a = [_limit(entry, jname, where, kind, key)
             for kind, key in (("acceleration", "max_acceleration"),
                               ("deceleration", "max_deceleration"))]  # fmt: skip
        j = _limit(entry, jname, where, "jerk", "max_jerk")
        if jname not in joint_names:
            if skipped is not None:
                skipped.append(jname)
            continue
        if jname not in actuated:
            continue
        if v is not None:
            vel[jname] = v
        if any(x is not None for x in a):
            acc[jname] = min(x for x in a if x is not None)
        if j is not None:
            jerk.append(jname)
    return JointLimits(vel, acc, tuple(jerk))
