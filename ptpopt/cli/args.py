"""The flags that several commands share, and the syntax of their values.

Number lists are strict (``0.5,1``: no spaces, no empty items, no NaN or
infinity); a value may start with ``-`` (:data:`VALUE_OPTIONS`).
"""

from __future__ import annotations

import argparse
import re
from collections.abc import Sequence
from typing import Any

import numpy as np

from ..exceptions import InvalidInputError
from ..outputs.ros import ROS_LAWS, ROS_TOPIC

VALUE_OPTIONS = (
    "--start",
    "--goal",
    "--start-xy",
    "--goal-xy",
    "--gravity-vector",
    "--accel-fraction",
    "--accel-time",
    "--min-clearance",
    "--recovery",
    "--dt",
    "--cycle-time",
    "--time-limit",
    "--workers",
)
"""Options whose value may start with ``-`` (a negative number, ``-inf``)."""

_NEGATIVE_VALUE = re.compile(r"^-(\d|\.|inf|nan)", re.IGNORECASE)
_NUMBER = re.compile(r"^[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?$")
_NONFINITE = re.compile(r"^[+-]?(inf|infinity|nan)$", re.IGNORECASE)


def join_negative_values(argv: Sequence[str]) -> list[str]:
    """Let ``--start -0.68,1.91`` (and ``--start -inf,1``) reach the flag's own check.

    argparse takes a value starting with ``-`` for an option; gluing it to its
    option (``--start=-0.68,1.91``) keeps it a value.
    """
    out: list[str] = []
    i = 0
    while i < len(argv):
        tok = argv[i]
        if tok in VALUE_OPTIONS and i + 1 < len(argv) and _NEGATIVE_VALUE.match(argv[i + 1]):
            out.append(f"{tok}={argv[i + 1]}")
            i += 2
            continue
        out.append(tok)
        i += 1
    return out


def number(text: str, flag: str) -> float:
    """One finite number, strictly parsed; :class:`InvalidInputError` naming ``flag``."""
    if _NONFINITE.match(text):
        raise InvalidInputError(f"{flag}: values must be finite numbers, got {text!r}")
    if not _NUMBER.match(text):
        what = "an empty value" if text == "" else repr(text)
        raise InvalidInputError(f"{flag}: {what} is not a number")
    return float(text)


def floats(text: str, flag: str, n: int | None = None) -> np.ndarray:
    """A comma-separated list of finite numbers, e.g. ``0.5,1`` (no spaces)."""
    if re.search(r"\s", text):
        raise InvalidInputError(
            f"{flag}: {text!r} contains a space; give the values comma-separated "
            "without spaces, e.g. 0.5,1"
        )
    items = text.split(",")
    for x in items:
        if _NONFINITE.match(x):
            raise InvalidInputError(f"{flag}: values must be finite numbers, got {x!r} in {text!r}")
        if not _NUMBER.match(x):
            what = "an empty value" if x == "" else f"{x!r} is not a number"
            raise InvalidInputError(
                f"{flag}: {text!r} is not a comma-separated list of numbers ({what})"
            )
    values = np.array([float(x) for x in items])
    if n is not None and values.size != n:
        raise InvalidInputError(f"{flag}: expected {n} values, got {values.size} ({text!r})")
    return values


def finite_float(text: str) -> float:
    """argparse type of the scalar number flags: finite floats only."""
    if _NONFINITE.match(text.strip()):
        raise argparse.ArgumentTypeError(f"must be a finite number, got {text!r}")
    if not _NUMBER.match(text):  # the lists' forms: no '1_0', no spaces
        raise argparse.ArgumentTypeError(f"not a number: {text!r}")
    return float(text)


class Parser(argparse.ArgumentParser):
    """argparse with one-line errors (``ptpopt optimize: error: ...``)."""

    def error(self, message: str) -> Any:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def add_robot_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("robot", help="bundled robot name (see `ptpopt robots`) or URDF path")
    g = p.add_mutually_exclusive_group()
    g.add_argument(
        "--gravity",
        dest="gravity",
        action="store_true",
        default=True,
        help="gravity along -z of the base frame (default)",
    )
    g.add_argument(
        "--no-gravity",
        dest="gravity",
        action="store_false",
        help="no gravity (e.g. the 2R arm in the horizontal plane)",
    )
    g.add_argument(
        "--gravity-vector",
        metavar="GX,GY,GZ",
        help="explicit gravity vector in the base frame [m/s^2]",
    )
    p.add_argument("--drives", metavar="TOML", help="drive sidecar file overriding the URDF's")
    _add_chain_args(p)
    p.add_argument(
        "--default-drive",
        metavar="FILE.toml",
        help="drive for joints with no drive data: a TOML file with the fields of a "
        "[drives.<joint>] table (gear_ratio, rotor_inertia, torque_constant, resistance, ...)",
    )
    p.add_argument(
        "--lock",
        metavar="JOINT=VALUE[,...]",
        action="append",
        help="lock joints at a position [rad] (e.g. one branch of a branching URDF); "
        "may be repeated; adds to a bundled arm's own locks",
    )
    p.add_argument(
        "--rotor-model",
        choices=("exact", "armature"),
        default="exact",
        help="rotor bodies (exact, default) or reflected inertia only",
    )
    p.add_argument(
        "--no-friction",
        dest="friction",
        action="store_false",
        help="set every joint's friction to 0 (what a frictionless model would claim)",
    )
    _add_ecosystem_args(p)


def _add_ecosystem_args(p: argparse.ArgumentParser) -> None:
    """Flags ``--rotor-srdf``, ``--srdf``, ``--joint-limits``, ``--xacro-arg``,
    ``--package-path``, ``--allow-massless``."""
    p.add_argument(
        "--rotor-srdf",
        metavar="FILE.srdf",
        help="rotor inertia and gear ratio per joint from an SRDF's <rotor_params> "
        "(Pinocchio's loadRotorParameters format); must agree with the URDF's drive data",
    )
    p.add_argument(
        "--srdf",
        metavar="FILE.srdf",
        help="a MoveIt SRDF whose <disable_collisions> link pairs the collision check "
        "skips (instead of the bundled arm's SRDF or the one beside the URDF)",
    )
    p.add_argument(
        "--joint-limits",
        metavar="FILE.yaml",
        help="MoveIt joint_limits.yaml: its max_velocity narrows a joint's speed limit "
        "(the stricter of it, the URDF's and the motor's wins), its max_acceleration "
        "sets an acceleration limit (as --max-accel); entries of joints the URDF "
        "does not have are skipped with a note",
    )
    p.add_argument(
        "--max-accel",
        metavar="A|JOINT=A,...",
        help="joint acceleration limit [rad/s^2]: one number for every joint, or "
        "JOINT=VALUE[,JOINT=VALUE...]; the reference becomes the time-optimal synchronised "
        "trapezoid within the speed and acceleration limits and every law keeps them "
        "(with --joint-limits the stricter wins)",
    )
    p.add_argument(
        "--no-effort-limits",
        dest="effort_limits",
        action="store_false",
        help="ignore the URDF's <limit effort> (by default they are joint torque limits: a "
        "reference over one is refused, exit 1, status 3, and the optimum keeps them)",
    )
    p.add_argument(
        "--xacro-arg",
        metavar="NAME:=VALUE",
        action="append",
        default=[],
        help="an argument of a .xacro robot file (repeatable)",
    )
    p.add_argument(
        "--package-path",
        metavar="DIR",
        action="append",
        default=[],
        help="where $(find PKG) of a .xacro file and package://PKG/ of the meshes look "
        "for packages (by the <name> in their package.xml), before ROS_PACKAGE_PATH and "
        "AMENT_PREFIX_PATH (repeatable)",
    )
    p.add_argument(
        "--allow-massless",
        action="store_true",
        help="accept moving links that carry geometry but no <inertial> (counted as "
        "massless; by default an error)",
    )


def add_move_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--start", help="start joint values [rad], comma-separated, e.g. 0.5,1")
    p.add_argument("--goal", help="goal joint values [rad], comma-separated")
    p.add_argument("--start-xy", help="planar arms: start tip position x,y [m] in the arm's plane")
    p.add_argument("--goal-xy", help="planar arms: goal tip position x,y [m]")
    p.add_argument(
        "--elbow",
        default="righty",
        choices=("righty", "lefty", "up", "down"),
        help="planar 2R elbow solution (default righty = down)",
    )


def _add_chain_args(p: argparse.ArgumentParser) -> None:
    """``--chain BASE:TIP`` and ``--free JOINT`` (see ``load_robot(chain=, free=)``)."""
    p.add_argument(
        "--chain",
        metavar="BASE:TIP",
        help="the arm inside a larger URDF: joints on the path BASE->TIP move, "
        "every other joint is locked (at 0), gravity is expressed in BASE's frame",
    )
    p.add_argument(
        "--free",
        metavar="JOINT",
        action="append",
        default=[],
        help="keep a gripper-like end joint that the gripper rule locks (repeatable)",
    )


def add_output_args(p: argparse.ArgumentParser, json_help: str, html_help: str) -> None:
    p.add_argument("--json", metavar="PATH", help=json_help)
    p.add_argument("--html", metavar="PATH", help=html_help)
    p.add_argument("--plots", metavar="DIR", help="write PNG figures (needs matplotlib)")


def add_ros_args(p: argparse.ArgumentParser) -> None:
    """``--ros-yaml``, ``--ros-yaml-goal``, ``--rosbag``, ``--ros-law``, ``--ros-effort``
    (need ptpopt[ros])."""
    g = p.add_argument_group("ROS 2 outputs (need ptpopt[ros]; one point every --dt)")
    g.add_argument(
        "--ros-yaml",
        metavar="PATH",
        help="write the motion as a trajectory_msgs/msg/JointTrajectory in YAML "
        "(positions, velocities, accelerations, time_from_start; effort empty unless "
        "--ros-effort), e.g. for /joint_trajectory_controller/joint_trajectory",
    )
    g.add_argument(
        "--ros-yaml-goal",
        action="store_true",
        help="--ros-yaml: write a control_msgs/action/FollowJointTrajectory goal "
        "(the same message under trajectory:) for ros2 action send_goal",
    )
    g.add_argument(
        "--rosbag",
        metavar="DIR",
        help=f"write a rosbag2 (MCAP storage) with the message on {ROS_TOPIC}; DIR must not exist",
    )
    g.add_argument(
        "--ros-law",
        "--ros-yaml-law",
        dest="ros_law",
        choices=ROS_LAWS,
        help="the motion that --ros-yaml and --rosbag hold (default: optimal)",
    )
    g.add_argument(
        "--ros-effort",
        action="store_true",
        help="fill each point's effort with the joint torques [N m]; only for a "
        "JointTrajectoryController with an effort command interface (a position-only "
        "one rejects such points)",
    )
