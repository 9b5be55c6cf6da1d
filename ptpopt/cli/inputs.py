"""The robot and the move that a command's flags describe."""

from __future__ import annotations

import argparse
import os
import re
import sys
from pathlib import Path
from typing import Any

import numpy as np

from ..exceptions import InvalidInputError
from .args import floats, number


def _xacro_args(args: argparse.Namespace) -> dict[str, str] | None:
    """``--xacro-arg NAME:=VALUE`` (repeatable) as a mapping; ``None`` if none."""
    out: dict[str, str] = {}
    for text in getattr(args, "xacro_arg", None) or ():
        name, sep, value = text.partition(":=")
        if not sep or not name.strip():
            raise InvalidInputError(f"--xacro-arg: {text!r} is not NAME:=VALUE")
        if name in out:
            raise InvalidInputError(f"--xacro-arg: {name!r} is given twice")
        out[name] = value
    return out or None


def _locks(args: argparse.Namespace) -> dict[str, float] | None:
    """``--lock j1=0.1,j2=0`` (repeatable) over a bundled arm's own locks; ``None`` if none."""
    if not getattr(args, "lock", None):
        return None
    from ..model.library import arm_spec

    spec = arm_spec(args.robot) if os.sep not in args.robot else None
    out: dict[str, float] = dict(spec.lock) if spec is not None else {}
    given: set[str] = set()
    for text in args.lock:
        if re.search(r"\s", text):
            raise InvalidInputError(
                f"--lock: {text!r} contains a space; give JOINT=VALUE pairs comma-separated "
                "without spaces, e.g. --lock finger1=0,finger2=0"
            )
        for item in text.split(","):
            name, eq, value = item.partition("=")
            if not eq or not name:
                raise InvalidInputError(f"--lock: {item!r} is not JOINT=VALUE (in --lock {text})")
            if name in given:
                raise InvalidInputError(f"--lock: joint {name!r} is given twice")
            given.add(name)
            out[name] = number(value, f"--lock {name}")
    return out


def _default_drive(args: argparse.Namespace) -> dict[str, Any] | None:
    """The ``--default-drive`` TOML file's fields, checked against the drive's."""
    path = getattr(args, "default_drive", None)
    if not path:
        return None
    from .._toml import read_toml
    from ..exceptions import DriveError
    from ..model.drives import FIELDS

    if not Path(path).is_file():
        raise InvalidInputError(f"--default-drive: file not found: {path}")
    data = read_toml(path, "--default-drive file", DriveError)
    if "drives" in data or "defaults" in data:
        data = data.get("defaults", {})  # a whole sidecar: take its [defaults]
    unknown = sorted(k for k in data if k not in FIELDS)
    if unknown:
        raise InvalidInputError(
            f"--default-drive {path}: unknown field(s) {', '.join(unknown)}; "
            f"a drive has {', '.join(FIELDS)}"
        )
    tables = sorted(k for k, v in data.items() if isinstance(v, dict))
    if tables:
        raise InvalidInputError(
            f"--default-drive {path}: expected the fields of one drive at the top level, "
            f"found table(s) {', '.join(tables)}"
        )
    return dict(data)


def load(args: argparse.Namespace) -> Any:
    from ..model.loader import load_robot

    gravity: Any = args.gravity
    if getattr(args, "gravity_vector", None):
        gravity = floats(args.gravity_vector, "--gravity-vector", 3)
    robot = load_robot(
        args.robot,
        gravity=gravity,
        drives=args.drives,
        rotor_model=args.rotor_model,
        lock=_locks(args),
        default_drive=_default_drive(args),
        srdf=getattr(args, "rotor_srdf", None),
        joint_limits=getattr(args, "joint_limits", None),
        xacro_args=_xacro_args(args),
        package_path=tuple(getattr(args, "package_path", None) or ()),
        friction=getattr(args, "friction", True),
        allow_massless=bool(getattr(args, "allow_massless", False)),
        collision_srdf=getattr(args, "srdf", None),
        acceleration_limits=_max_accel(getattr(args, "max_accel", None)),
        effort_limits=bool(getattr(args, "effort_limits", True)),
        **_chain_kwargs(args),
    )
    for note in robot.notes:
        print(f"ptpopt: note: {note}", file=sys.stderr)
    return robot


def _max_accel(text: str | None) -> float | dict[str, float] | None:
    """``--max-accel``: a number for every joint, or ``JOINT=VALUE[,...]``."""
    if text is None:
        return None
    if "=" not in text:
        try:
            value = float(text)
        except ValueError:
            raise InvalidInputError(
                f"--max-accel expects a number [rad/s^2] or JOINT=VALUE[,JOINT=VALUE...], "
                f"got {text!r}"
            ) from None
        return value
    out: dict[str, float] = {}
    for item in text.split(","):
        name, sep, value = item.partition("=")
        name = name.strip()
        try:
            if not (sep and name):
                raise ValueError
            number = float(value)
        except ValueError:
            raise InvalidInputError(f"--max-accel: {item!r} is not JOINT=VALUE") from None
        if name in out:
            raise InvalidInputError(f"--max-accel: joint {name!r} is given twice")
        out[name] = number
    return out


def _chain_kwargs(args: argparse.Namespace) -> dict[str, Any]:
    """The ``chain``/``free`` keywords of :func:`load_robot` from ``--chain``/``--free``."""
    out: dict[str, Any] = {"free": tuple(getattr(args, "free", None) or ())}
    chain = getattr(args, "chain", None)
    if chain is not None:
        if chain.count(":") != 1:
            raise InvalidInputError(f"--chain expects BASE_LINK:TIP_LINK, got {chain!r}")
        out["chain"] = chain
    return out


def move(args: argparse.Namespace, robot: Any) -> tuple[np.ndarray, np.ndarray]:
    from ..model.kinematics import planar_ik

    n = robot.n_joints
    if args.start is not None and args.start_xy is not None:
        raise InvalidInputError("give --start or --start-xy, not both")
    if args.goal is not None and args.goal_xy is not None:
        raise InvalidInputError("give --goal or --goal-xy, not both")
    if args.start is not None:
        q0 = floats(args.start, "--start", n)
    elif args.start_xy is not None:
        q0 = planar_ik(robot, floats(args.start_xy, "--start-xy", 2), args.elbow)
    else:
        raise InvalidInputError("missing --start (joint values, rad) or --start-xy (x,y in m)")
    if args.goal is not None:
        q1 = floats(args.goal, "--goal", n)
    elif args.goal_xy is not None:
        q1 = planar_ik(robot, floats(args.goal_xy, "--goal-xy", 2), args.elbow)
    else:
        raise InvalidInputError("missing --goal (joint values, rad) or --goal-xy (x,y in m)")
    return q0, q1
