"""ROS 2 outputs: a result's motion as a ``trajectory_msgs/msg/JointTrajectory``.

* :func:`joint_trajectory`: the message as plain data (nested dicts and
  lists), one point every ``dt`` [s], sampled exactly as the CSV
  (:func:`~ptpopt.outputs.writers.sampled`);
* :func:`follow_joint_trajectory_goal`: the same message as a
  ``control_msgs/action/FollowJointTrajectory`` goal (under ``trajectory:``);
* :func:`write_ros_yaml`: either of them as YAML, the text ``ros2 topic pub``
  and ``ros2 action send_goal`` take (needs PyYAML);
* :func:`write_rosbag`: a rosbag2 folder (MCAP storage) with the message on
  :data:`ROS_TOPIC`, written by the pure-Python ``rosbags`` library (no ROS
  install needed).

``effort`` is left empty unless asked for (``effort=True``, CLI
``--ros-effort``): ros2_controllers' ``JointTrajectoryController`` rejects
points that carry efforts unless it has an ``effort`` command interface, and
the usual arm configuration (the UR driver's ``joint_trajectory_controller``,
for one) commands positions only.

PyYAML and rosbags are imported only when a file is written: ``pip install
"ptpopt[ros]"``. Every output is all or none (written to a temporary path
beside its target, renamed once complete).
"""

from __future__ import annotations

import math
import os
import time
from pathlib import Path
from typing import Any

import numpy as np

from ..exceptions import InvalidInputError, MissingDependencyError, PtpoptError
from .writers import StagedOutputs, atomic_text, sampled

ROS_TOPIC = "/joint_trajectory"
"""The topic :func:`write_rosbag` writes the message on by default."""

TRAJECTORY_TYPE = "trajectory_msgs/msg/JointTrajectory"
"""The ROS 2 message type of :func:`joint_trajectory`."""

GOAL_TYPE = "control_msgs/action/FollowJointTrajectory"
"""The ROS 2 action whose goal :func:`follow_joint_trajectory_goal` builds."""

ROS_LAWS = ("optimal", "reference")
"""Which motion of a result to export: the returned one, or the reference."""

ROS_MAX_POINTS = 1_000_000
"""Most trajectory points :func:`joint_trajectory` makes (a typo guard on ``dt``)."""

ROSBAG_VERSION = 8
"""rosbag2 metadata version written (that of ROS 2 Jazzy's rosbag2)."""

_NANO = 1_000_000_000


def time_from_start(t: float) -> dict[str, int]:
    """``builtin_interfaces/msg/Duration`` of ``t`` [s] as ``{"sec", "nanosec"}``.

    ``sec = floor(t)``, ``nanosec = round((t - sec) 1e9)``, carried into
    ``sec`` when it rounds to 10^9, so that ``0 <= nanosec < 10^9``.

    Raises:
        InvalidInputError: ``t`` is negative, not finite, or beyond int32 seconds.
    """
    if not (math.isfinite(t) and 0 <= t < 2**31 - 1):
        raise InvalidInputError(f"time_from_start must be a finite time >= 0 s, got {t!r}")
    sec = math.floor(t)
    nanosec = round((t - sec) * 1e9)
    if nanosec >= _NANO:
        sec, nanosec = sec + 1, nanosec - _NANO
    return {"sec": int(sec), "nanosec": int(nanosec)}


def check_ros_points(result: Any, dt: float, max_points: int = ROS_MAX_POINTS) -> int:
    """The number of points :func:`joint_trajectory` makes, checked.

    Raises:
        InvalidInputError: ``dt`` is not a finite time > 0 s, or the message
            would have more than ``max_points`` points.
    """
    if isinstance(dt, bool) or not isinstance(dt, (int, float)) or not (np.isfinite(dt) and dt > 0):
        raise InvalidInputError(f"dt must be a finite time > 0 s, got {dt!r}")
    n = int(np.floor(result.duration / dt)) + 2  # at most; sample() adds T unless it is k dt
    if n > max_points:
        raise InvalidInputError(
            f"dt = {dt:g} s would make about {n:,} trajectory points (T = "
            f"{result.duration:g} s), more than the limit of {max_points:,}; use a larger dt"
        )
    return n


def joint_trajectory(
    robot: Any,
    result: Any,
    dt: float = 1e-3,
    law: str = "optimal",
    *,
    header: bool = True,
    max_points: int = ROS_MAX_POINTS,
    effort: bool = False,
) -> dict[str, Any]:
    """One motion of ``result`` as a ``trajectory_msgs/msg/JointTrajectory``.

    Args:
        robot: The robot ``result`` was optimised for (its
            ``inverse_dynamics`` gives the efforts).
        result: A :class:`~ptpopt.Result`.
        dt: Time between points in [s]; the points are the CSV's
            (``t = 0, dt, 2 dt, ..., T``, the last exactly at ``T``).
        law: ``"optimal"`` (the returned motion) or ``"reference"``.
        header: Include ``header`` (stamp zero: "start on receipt" for a
            controller; ``frame_id`` empty). The field is optional in YAML.
        max_points: Refuse a ``dt`` that gives more points than this.
        effort: Fill each point's ``effort`` with the joint torques; by
            default it is empty, as a position-controlled
            ``JointTrajectoryController`` requires.

    Returns:
        ``{"header", "joint_names", "points"}``; each point has
        ``positions`` [rad], ``velocities`` [rad/s], ``accelerations``
        [rad/s^2], ``effort`` (empty, or with ``effort`` the joint torques
        [N m] from ``robot.inverse_dynamics``, rotors included, as in the
        CSV) and ``time_from_start`` (:func:`time_from_start`). Plain Python
        types only.

    Raises:
        InvalidInputError: Unknown ``law``, bad ``dt``, too many points, or
            a robot whose joints are not the result's.
    """
    if law not in ROS_LAWS:
        raise InvalidInputError(f"law must be one of {', '.join(ROS_LAWS)}, got {law!r}")
    names = list(robot.joint_names)
    if names != list(result.joint_names):
        raise InvalidInputError(
            f"the robot's joints ({', '.join(names)}) are not the result's "
            f"({', '.join(result.joint_names)})"
        )
    check_ros_points(result, dt, max_points)
    t, q, v, a, tau = sampled(robot, getattr(result, law), dt)
    points = [
        {
            "positions": q[k].tolist(),
            "velocities": v[k].tolist(),
            "accelerations": a[k].tolist(),
            "effort": tau[k].tolist() if effort else [],
            "time_from_start": time_from_start(float(t[k])),
        }
        for k in range(len(t))
    ]
    msg: dict[str, Any] = {}
    if header:
        msg["header"] = {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": ""}
    msg.update(joint_names=names, points=points)
    return msg


def follow_joint_trajectory_goal(trajectory: dict[str, Any]) -> dict[str, Any]:
    """A ``control_msgs/action/FollowJointTrajectory`` goal executing ``trajectory``.

    ``{"trajectory": trajectory}``; the goal's other fields (tolerances,
    ``goal_time_tolerance``) are left out, so the action server's defaults
    apply (ROS fills omitted fields with zeros, "unspecified").
    """
    return {"trajectory": trajectory}


def _yaml() -> Any:
    try:
        import yaml
    except ImportError:
        raise MissingDependencyError("writing ROS YAML", "PyYAML", "ros") from None
    return yaml


def write_ros_yaml(
    path: str | os.PathLike[str],
    robot: Any,
    result: Any,
    dt: float = 1e-3,
    law: str = "optimal",
    *,
    goal: bool = False,
    header: bool = True,
    effort: bool = False,
) -> None:
    """Write :func:`joint_trajectory` as YAML (with ``goal``, as an action goal).

    ``goal=False``: a ``trajectory_msgs/msg/JointTrajectory`` (for ``ros2
    topic pub``); ``goal=True``: a ``control_msgs/action/FollowJointTrajectory``
    goal, the same message under ``trajectory:`` (for ``ros2 action
    send_goal``). Floats are written in full (``repr``), so they read back
    bit for bit. Written atomically; missing parent folders are created.

    ``effort``: as for :func:`joint_trajectory` (empty by default).

    Raises:
        MissingDependencyError: PyYAML is not installed.
        InvalidInputError: As :func:`joint_trajectory`.
        OSError: The file cannot be written (``path`` is then untouched).
    """
    yaml = _yaml()
    msg = joint_trajectory(robot, result, dt, law, header=header, effort=effort)
    data = follow_joint_trajectory_goal(msg) if goal else msg
    kind = f"{GOAL_TYPE} goal" if goal else TRAJECTORY_TYPE
    text = yaml.safe_dump(data, sort_keys=False, default_flow_style=None, width=1 << 16)
    first = f"# {kind}: {law} motion of {robot.name}, T = {result.duration!r} s, dt = {dt!r} s\n"
    with atomic_text(path) as fh:
        fh.write(first + text)


def _rosbags() -> tuple[Any, Any, Any, Any]:
    """``(Writer, WriterError, StoragePlugin, typestore)`` from rosbags (Jazzy's types)."""
    try:
        from rosbags.rosbag2 import StoragePlugin, Writer, WriterError
        from rosbags.typesys import Stores, get_typestore
    except ImportError:
        raise MissingDependencyError("writing a rosbag2", "rosbags", "ros") from None
    return Writer, WriterError, StoragePlugin, get_typestore(Stores.ROS2_JAZZY)


def check_new_bag(path: str | os.PathLike[str]) -> None:
    """Refuse a rosbag2 target that exists already (rosbag2 writes a new folder).

    Raises:
        InvalidInputError: ``path`` exists.
    """
    p = Path(path)
    if p.exists() or p.is_symlink():
        raise InvalidInputError(
            f"rosbag {p} already exists: a rosbag2 is written to a new folder; "
            "remove it or give another path"
        )


def write_rosbag(
    path: str | os.PathLike[str],
    robot: Any,
    result: Any,
    dt: float = 1e-3,
    law: str = "optimal",
    *,
    topic: str = ROS_TOPIC,
    timestamp: int | None = None,
    effort: bool = False,
) -> None:
    """Write a rosbag2 folder (MCAP storage) holding :func:`joint_trajectory`.

    One message of type :data:`TRAJECTORY_TYPE` on ``topic``, CDR-encoded,
    recorded at ``timestamp`` [ns since the epoch] (default: now); the
    folder holds ``metadata.yaml`` and ``<name>.mcap``, rosbag2 version
    :data:`ROSBAG_VERSION`. Built in a hidden temporary folder beside
    ``path`` and renamed onto it once complete. ``effort``: as for
    :func:`joint_trajectory` (empty by default).

    Raises:
        MissingDependencyError: rosbags is not installed.
        InvalidInputError: ``path`` exists, or as :func:`joint_trajectory`.
        PtpoptError: rosbags cannot write the bag.
    """
    check_new_bag(path)
    writer_cls, writer_error, storage, typestore = _rosbags()
    data = joint_trajectory(robot, result, dt, law, effort=effort)
    msg = ros_message(data, TRAJECTORY_TYPE, typestore)
    raw = typestore.serialize_cdr(msg, TRAJECTORY_TYPE)
    stamp = time.time_ns() if timestamp is None else int(timestamp)
    with StagedOutputs() as staged:
        tmp = staged.new_directory(path)
        try:
            with writer_cls(tmp, version=ROSBAG_VERSION, storage_plugin=storage.MCAP) as w:
                connection = w.add_connection(topic, TRAJECTORY_TYPE, typestore=typestore)
                w.write(connection, stamp, raw)
        except writer_error as err:
            raise PtpoptError(f"cannot write rosbag {path}: {err}") from None
        staged.commit()


# --------------------------------------------------------------------------
# plain data -> rosbags message objects

_ARRAY_DTYPES = {"byte": "uint8", "char": "uint8", "octet": "uint8"}


def ros_message(data: dict[str, Any], msgtype: str, typestore: Any) -> Any:
    """``data`` (nested dicts and lists, as in the YAML) as a rosbags message object.

    Checked against the type's definition in ``typestore`` (a rosbags
    ``Typestore``): a key the type has no field for raises; a field
    missing from ``data`` takes ROS's default (zero, ``''``, empty).
    Numeric sequences become numpy arrays, as rosbags' serialiser wants.

    Raises:
        InvalidInputError: Unknown type, unknown field, or not a mapping.
    """
    if msgtype not in typestore.fielddefs:
        raise InvalidInputError(f"unknown ROS message type {msgtype!r}")
    if not isinstance(data, dict):
        raise InvalidInputError(f"{msgtype}: expected a mapping, got {type(data).__name__}")
    _, fields = typestore.fielddefs[msgtype]
    names = [name for name, _ in fields]
    unknown = sorted(set(data) - set(names))
    if unknown:
        raise InvalidInputError(
            f"{msgtype} has no field {', '.join(unknown)}; its fields are {', '.join(names)}"
        )
    values = {name: _field(data.get(name), desc, typestore) for name, desc in fields}
    return typestore.types[msgtype](**values)


def _field(value: Any, desc: tuple[Any, Any], typestore: Any) -> Any:
    from rosbags.interfaces import Nodetype

    kind, rest = desc
    if kind == Nodetype.NAME:
        return ros_message({} if value is None else value, rest, typestore)
    if kind == Nodetype.BASE:
        if value is not None:
            return value
        return "" if rest[0] == "string" else (False if rest[0] == "bool" else 0)
    (item_kind, item_rest), length = rest  # ARRAY (fixed length) or SEQUENCE
    items = list(value) if value is not None else [None] * (length if kind == Nodetype.ARRAY else 0)
    if item_kind == Nodetype.BASE and item_rest[0] != "string":
        base = item_rest[0]
        return np.array([0 if x is None else x for x in items], dtype=_ARRAY_DTYPES.get(base, base))
    return [_field(x, (item_kind, item_rest), typestore) for x in items]
