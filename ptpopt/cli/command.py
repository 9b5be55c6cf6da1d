"""Command-line interface: ``ptpopt optimize|bound|paper|program|identify|info|robots``.

Conventions, one helper per concern:

* input: number lists are strict (``0.5,1``: no spaces, no empty items, no
  NaN or infinity); errors name the flags the user typed, never the API's
  argument names (:func:`cli_message`);
* errors in the input print one line on stderr and exit with status 2
  (argparse's convention for usage errors); a result that is not a success
  (an optimisation with ``success`` False, a bound IPOPT did not converge
  on) prints its reason on stderr and exits with status 1;
* outputs (``--json``, ``--csv``, ``--html``, ``--plots``, ``--ros-yaml``,
  ``--rosbag``) are written all or none: each to a temporary file beside its
  target, renamed once every requested output is complete; missing parent
  folders are created for all;
* a closed stdout (``ptpopt paper | head -1``) ends printing quietly; the
  requested files are still written.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib.util
import logging
import os
import re
import sys
import time
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..bound import HESSIANS, VARIANTS
from ..bound import MESH_INTERVALS as BOUND_INTERVALS
from ..energy import BUSES, GEARBOXES
from ..exceptions import InvalidInputError, JerkLimitWarning, MissingDependencyError, PtpoptError
from ..optimize.piecewise_linear import FAST_MAX_TIME, MAX_KNOTS
from ..optimize.registry import LAWS
from ..outputs.replay import MESH_MODES
from ..outputs.ros import ROS_LAWS, ROS_TOPIC, check_ros_points
from ..outputs.writers import (
    CSV_MAX_ROWS,
    StagedOutputs,
    check_csv_rows,
    check_target,
    file_sha256,
    write_csv,
    write_json,
)
from ..version import __version__
from .identify import add_identify_parser
from .program import add_program_parser, report_stream

# --------------------------------------------------------------------------
# number input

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


def _join_negative_values(argv: Sequence[str]) -> list[str]:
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


def _number(text: str, flag: str) -> float:
    """One finite number, strictly parsed; :class:`InvalidInputError` naming ``flag``."""
    if _NONFINITE.match(text):
        raise InvalidInputError(f"{flag}: values must be finite numbers, got {text!r}")
    if not _NUMBER.match(text):
        what = "an empty value" if text == "" else repr(text)
        raise InvalidInputError(f"{flag}: {what} is not a number")
    return float(text)


def _floats(text: str, flag: str, n: int | None = None) -> np.ndarray:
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


def _finite_float(text: str) -> float:
    """argparse type of the scalar number flags: finite floats only."""
    if _NONFINITE.match(text.strip()):
        raise argparse.ArgumentTypeError(f"must be a finite number, got {text!r}")
    if not _NUMBER.match(text):  # the lists' forms: no '1_0', no spaces
        raise argparse.ArgumentTypeError(f"not a number: {text!r}")
    return float(text)


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (``ptpopt optimize: error: ...``)."""

    def error(self, message: str) -> Any:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


# --------------------------------------------------------------------------
# messages: API argument names -> the flags the user typed

_FLAG_NAMES: tuple[tuple[str, str], ...] = (
    (r"\block=\{\.\.\.\}", "--lock JOINT=VALUE[,...]"),
    (r"\bdefault_drive=\.\.\.", "--default-drive FILE.toml"),
    (r"\bdefault_drive=", "--default-drive FILE.toml"),
    (r"\bdrives=<sidecar\.toml>", "--drives FILE.toml"),
    (r"\blaw='([\w-]+)'", r"--law \1"),
    (r"\bmeshes='(\w+)'", r"--meshes \1"),
    (r"\bnodes=(\d+)", r"--nodes \1"),
    (r"\baccel_fraction\b", "--accel-fraction"),
    (r"\baccel_time\b", "--accel-time"),
    (r"\bmin_clearance\b", "--min-clearance"),
    (r"\breshape_bottleneck\b", "--reshape-bottleneck"),
    (r"\brotor_model\b", "--rotor-model"),
    (r"^knots\b", "--knots"),
    (r"^recovery\b", "--recovery"),
    (r"^dt = ", "--dt "),
    (r"^dt\b", "--dt"),
    (r"; use a larger dt$", "; use a larger --dt"),
)


def cli_message(message: str) -> str:
    """An API error message with its argument names replaced by the CLI's flags."""
    for pattern, flag in _FLAG_NAMES:
        message = re.sub(pattern, flag, message)
    return message


# --------------------------------------------------------------------------
# stdout that may be closed early (``| head -1``)

_stdout_open = True
_report_to_stderr = False
"""An output goes to stdout (``--json -``): the report goes to stderr instead."""


def _say(*lines: str) -> None:
    """Print to stdout; once the reader has gone, print nothing more."""
    global _stdout_open
    if _report_to_stderr:
        for line in lines:
            print(line, file=sys.stderr)
        return
    if not _stdout_open:
        return
    try:
        for line in lines:
            print(line)
        sys.stdout.flush()
    except BrokenPipeError:
        _stdout_open = False
        _silence_stdout()


def _silence_stdout() -> None:
    """Point stdout at /dev/null so that the interpreter's last flush is quiet."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError):
        pass


def _fail(message: str) -> None:
    """A failure's reason, one line on stderr."""
    print(f"ptpopt: {message}", file=sys.stderr)


# --------------------------------------------------------------------------
# robot and move


def _add_robot_args(p: argparse.ArgumentParser) -> None:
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


def _add_move_args(p: argparse.ArgumentParser) -> None:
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
            out[name] = _number(value, f"--lock {name}")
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


def _load(args: argparse.Namespace) -> Any:
    from ..model.robot import load_robot

    gravity: Any = args.gravity
    if getattr(args, "gravity_vector", None):
        gravity = _floats(args.gravity_vector, "--gravity-vector", 3)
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


def _chain_kwargs(args: argparse.Namespace) -> dict[str, Any]:
    """The ``chain``/``free`` keywords of :func:`load_robot` from ``--chain``/``--free``."""
    out: dict[str, Any] = {"free": tuple(getattr(args, "free", None) or ())}
    chain = getattr(args, "chain", None)
    if chain is not None:
        if chain.count(":") != 1:
            raise InvalidInputError(f"--chain expects BASE_LINK:TIP_LINK, got {chain!r}")
        out["chain"] = chain
    return out


def _move(args: argparse.Namespace, robot: Any) -> tuple[np.ndarray, np.ndarray]:
    from ..model.kinematics import planar_ik

    n = robot.n_joints
    if args.start is not None and args.start_xy is not None:
        raise InvalidInputError("give --start or --start-xy, not both")
    if args.goal is not None and args.goal_xy is not None:
        raise InvalidInputError("give --goal or --goal-xy, not both")
    if args.start is not None:
        q0 = _floats(args.start, "--start", n)
    elif args.start_xy is not None:
        q0 = planar_ik(robot, _floats(args.start_xy, "--start-xy", 2), args.elbow)
    else:
        raise InvalidInputError("missing --start (joint values, rad) or --start-xy (x,y in m)")
    if args.goal is not None:
        q1 = _floats(args.goal, "--goal", n)
    elif args.goal_xy is not None:
        q1 = planar_ik(robot, _floats(args.goal_xy, "--goal-xy", 2), args.elbow)
    else:
        raise InvalidInputError("missing --goal (joint values, rad) or --goal-xy (x,y in m)")
    return q0, q1


def _provenance(args: argparse.Namespace, robot: Any) -> dict[str, Any]:
    """What the JSON records about the run: robot, URDF and its hash, version, options."""
    from ..model.library import arm_spec

    argument = str(getattr(args, "robot", robot.name))
    spec = arm_spec(argument) if os.sep not in argument else None
    drives = getattr(args, "drives", None) or (str(spec.sidecar) if spec is not None else None)
    src = robot.source

    def sha(p: Any) -> str | None:
        return file_sha256(p) if p and Path(p).is_file() else None

    options = {
        k: v
        for k, v in sorted(vars(args).items())
        if k not in ("func", "command") and v is not None
    }
    return {
        "robot": {
            "name": robot.name,
            "argument": argument,
            "urdf": str(src) if src else None,
            "urdf_sha256": sha(src),
            "drives": str(drives) if drives else None,
            "drives_sha256": sha(drives),
            "default_drive": getattr(args, "default_drive", None),
            "locked": dict(robot.locked),
            "joint_names": list(robot.joint_names),
        },
        "ptpopt_version": __version__,
        "command": args.command,
        "cli_options": options,
    }


# --------------------------------------------------------------------------
# outputs: checked before the work, written all or none after it


def _precheck_outputs(args: argparse.Namespace, robots: Sequence[Any]) -> None:
    """Refuse, before any optimisation, outputs that cannot be made."""
    for flag in ("json", "csv", "html", "plots"):
        if getattr(args, flag, None):
            check_target(getattr(args, flag), folder=flag == "plots")
    html = getattr(args, "html", None)
    if html:
        if Path(html).suffix.lower() not in (".html", ".htm"):
            raise InvalidInputError(
                f"--html: the replay is an HTML file; give a path ending in .html, got {html}"
            )
        from ..outputs.replay import check_meshes

        for robot in {id(r): r for r in robots}.values():
            check_meshes(robot, getattr(args, "meshes", "auto"))
    if getattr(args, "plots", None) and importlib.util.find_spec("matplotlib") is None:
        raise InvalidInputError('--plots needs matplotlib: pip install "ptpopt[plot]"')
    _precheck_ros(args)


def _precheck_ros(args: argparse.Namespace) -> None:
    """Refuse ROS outputs that cannot be made: flags without their output, a bag that exists."""
    path, bag = getattr(args, "ros_yaml", None), getattr(args, "rosbag", None)
    if getattr(args, "ros_yaml_goal", False) and not path:
        raise InvalidInputError("--ros-yaml-goal needs --ros-yaml PATH")
    if getattr(args, "ros_law", None) and not (path or bag):
        raise InvalidInputError("--ros-law needs --ros-yaml PATH or --rosbag DIR")
    if getattr(args, "ros_effort", False) and not (path or bag):
        raise InvalidInputError("--ros-effort needs --ros-yaml PATH or --rosbag DIR")
    if path:
        check_target(path)
        if importlib.util.find_spec("yaml") is None:
            raise MissingDependencyError("--ros-yaml", "PyYAML", "ros")
    if bag:
        if Path(bag).exists() or Path(bag).is_symlink():
            raise InvalidInputError(
                f"--rosbag: {bag} already exists; a rosbag2 is written to a new folder: "
                "remove it or give another path"
            )
        check_target(bag, folder=True)
        if importlib.util.find_spec("rosbags") is None:
            raise MissingDependencyError("--rosbag", "rosbags", "ros")


def _write_one(target: str, write: Callable[[], Any]) -> Any:
    """Run a staged write; an OS error names the requested file, not the temporary one."""
    try:
        return write()
    except OSError as err:
        raise PtpoptError(f"cannot write {target}: {err.strerror or err}") from None


def _write_outputs(
    args: argparse.Namespace,
    cases: list[tuple[str, Any, Any]],
    payload: Any = None,
    csv: tuple[Any, Any] | None = None,
) -> list[str]:
    """Write every requested output, all or none; returns the lines to print."""
    lines: list[str] = []
    html, plots = getattr(args, "html", None), getattr(args, "plots", None)
    with StagedOutputs() as staged:
        if getattr(args, "json", None):
            tmp = staged.file(args.json)
            _write_one(args.json, lambda: write_json(tmp, payload))
            lines.append(f"wrote {args.json}")
        if csv is not None and getattr(args, "csv", None):
            tmp = staged.file(args.csv)
            _write_one(args.csv, lambda: write_csv(tmp, csv[0], csv[1], args.dt))
            lines.append(f"wrote {args.csv}")
        if csv is not None:
            lines += _write_ros(args, staged, csv[0], csv[1])
        if html:
            _write_one(html, lambda: _replay(args, cases, staged.file(html)))
            lines.append(f"wrote {html}")
        if plots:
            obstacles = getattr(args, "obstacles", None)
            files = _write_one(plots, lambda: _plots(cases, staged.directory(plots), obstacles))
            lines.append(f"wrote {len(files)} figures to {plots}")
        staged.commit()
    return lines


def _write_ros(args: argparse.Namespace, staged: StagedOutputs, robot: Any, res: Any) -> list[str]:
    """Stage ``--ros-yaml`` and ``--rosbag`` (the points of ``--csv``, one law)."""
    from ..outputs.ros import write_ros_yaml, write_rosbag

    lines: list[str] = []
    law = getattr(args, "ros_law", None) or "optimal"
    path, bag = getattr(args, "ros_yaml", None), getattr(args, "rosbag", None)
    effort = bool(getattr(args, "ros_effort", False))
    if path:
        tmp = staged.file(path)
        goal = bool(getattr(args, "ros_yaml_goal", False))
        _write_one(
            path,
            lambda: write_ros_yaml(tmp, robot, res, args.dt, law, goal=goal, effort=effort),
        )
        lines.append(f"wrote {path}")
    if bag:
        folder = staged.new_directory(bag)
        _write_one(bag, lambda: write_rosbag(folder, robot, res, args.dt, law, effort=effort))
        lines.append(f"wrote {bag}")
    return lines


def _replay(args: argparse.Namespace, cases: list[tuple[str, Any, Any]], path: Path) -> Path:
    from ..outputs.replay import replay_html, replay_html_cases

    meshes = getattr(args, "meshes", "auto")
    obstacles = getattr(args, "obstacles", None)
    if len(cases) == 1:
        return replay_html(cases[0][1], cases[0][2], path, meshes=meshes, obstacles=obstacles)
    return replay_html_cases(
        cases, path, title="The paper's cases (a)-(d)", meshes=meshes, obstacles=obstacles
    )


def _plots(cases: list[tuple[str, Any, Any]], directory: Path, obstacles: Any = None) -> list[Path]:
    from ..outputs.plots import write_plots, write_plots_cases

    if len(cases) == 1:
        return write_plots(cases[0][1], cases[0][2], directory, obstacles=obstacles)
    return write_plots_cases(cases, directory, obstacles=obstacles)


def _steps(args: argparse.Namespace, total: int, label: str) -> Any:
    """A progress bar of ``total`` steps on stderr when it is a terminal (not with --quiet)."""
    from ..program.progress import Progress

    mode = None if args.quiet else "tty"
    return Progress(total, mode, sys.stderr, label=label, unit="step", leave=False)


def _verdict(results: Sequence[Any]) -> int:
    """Exit status of optimisation results: 1, with each reason on stderr, unless all succeed."""
    code = 0
    for r in results:
        if not r.success:
            _fail(f"not a success (status {int(r.status)}): {r.message}")
            code = 1
    return code


# --------------------------------------------------------------------------
# commands


def _check_dt(dt: float) -> None:
    if not (np.isfinite(dt) and dt > 0):
        raise InvalidInputError(f"--dt must be a finite time > 0 s, got {dt}")


def _optimize_one(args: argparse.Namespace, robot: Any, q0: Any, q1: Any) -> Any:
    """``optimize`` with the command line's options."""
    from ..energy import EnergyModel
    from ..optimize import optimize

    return optimize(
        robot,
        q0,
        q1,
        law=args.law,
        accel_fraction=args.accel_fraction,
        accel_time=args.accel_time,
        collision=not args.no_collision,
        obstacles=args.obstacles,
        min_clearance=args.min_clearance,
        energy_model=EnergyModel(bus=args.bus, recovery=args.recovery, gearbox=args.gearbox),
        **_law_keywords(args),
    )


def _law_keywords(args: argparse.Namespace) -> dict[str, Any]:
    """``law_options`` from ``--knots``, ``--reshape-bottleneck``, ``--transcription-start``,
    ``--search`` and ``--time-limit`` (none given: the law's defaults)."""
    start = getattr(args, "transcription_start", "auto")
    search = getattr(args, "search", "thorough")
    limit = getattr(args, "time_limit", None)
    if start == "auto" and search == "thorough" and limit is None:
        if args.knots is None and not args.reshape_bottleneck:
            return {}
        if args.law != "piecewise-linear":
            raise InvalidInputError("--knots and --reshape-bottleneck need --law piecewise-linear")
    if args.law != "piecewise-linear":
        flag = (
            "--transcription-start"
            if start != "auto"
            else "--search"
            if search != "thorough"
            else "--time-limit"
        )
        raise InvalidInputError(f"{flag} needs --law piecewise-linear")
    if limit is not None and not limit > 0:
        raise InvalidInputError(f"--time-limit must be a time > 0 s, got {limit:g}")
    from ..optimize.piecewise_linear import DEFAULT_KNOTS, PiecewiseLinearOptions

    knots = DEFAULT_KNOTS if args.knots is None else args.knots
    return {
        "law_options": PiecewiseLinearOptions(
            knots=knots,
            reshape_bottleneck=args.reshape_bottleneck,
            transcription_start=None if start == "auto" else start == "on",
            search=search,
            max_time=limit,
        )
    }


@contextlib.contextmanager
def _notes(enabled: bool = True) -> Any:
    """Print the library's notes (INFO on the ``ptpopt`` logger, e.g. a hand-over) on stderr."""
    if not enabled:
        yield
        return
    log = logging.getLogger("ptpopt")
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter("ptpopt: note: %(message)s"))
    level = log.level
    log.addHandler(handler)
    log.setLevel(logging.INFO)
    try:
        yield
    finally:
        log.removeHandler(handler)
        log.setLevel(level)


def _cmd_optimize(args: argparse.Namespace) -> int:
    from ..program.progress import Busy

    _check_dt(args.dt)
    robot = _load(args)
    q0, q1 = _move(args, robot)
    _precheck_outputs(args, [robot])
    with Busy("optimizing", enabled=not args.quiet), _notes(enabled=not args.quiet):
        res = _optimize_one(args, robot, q0, q1)
    if args.csv:
        check_csv_rows(res, args.dt)  # before anything is printed or written
    if args.ros_yaml or args.rosbag:
        check_ros_points(res, args.dt)
    geometry = _collision_geometry(args, robot)
    _say(
        f"robot {robot.name!r}, joints {', '.join(robot.joint_names)}",
        f"start [rad]: {np.array2string(res.q_start, precision=6, separator=', ')}",
        f"goal  [rad]: {np.array2string(res.q_goal, precision=6, separator=', ')}",
        res.summary(),
    )
    if geometry and geometry["visual_fallback_links"]:
        _say(
            "collision check: no <collision> geometry, visual geometry used for "
            + ", ".join(geometry["visual_fallback_links"])
        )
    payload = {**res.to_dict(), **_provenance(args, robot)} if args.json else None
    if payload is not None:
        payload["collision_geometry"] = geometry
    _say(*_write_outputs(args, [(robot.name, robot, res)], payload, csv=(robot, res)))
    return _verdict([res])


def _collision_geometry(args: argparse.Namespace, robot: Any) -> dict[str, Any] | None:
    """The geometry the collision check used: its SRDF and the links checked with
    their visual geometry (no ``<collision>``); ``None`` with ``--no-collision``."""
    if getattr(args, "no_collision", True):
        return None
    from ..collision import CollisionChecker

    checker = CollisionChecker.for_robot(robot, getattr(args, "obstacles", None))  # cached
    return {
        "srdf": str(checker.srdf) if checker.srdf is not None else None,
        "visual_fallback_links": list(checker.fallback_links),
    }


def _paper_entry(case: Any) -> dict[str, Any]:
    return {
        "case": case.label,
        "elbow": case.elbow,
        "gravity": case.gravity,
        "paper": {
            "E_ref_mJ": case.paper_e_ref,
            "E_opt_mJ": case.paper_e_opt,
            "saving_percent": case.paper_saving,
            "h1": case.paper_h1,
            "alpha": case.paper_alpha,
        },
    }


def _case_label(case: Any) -> str:
    return f"case ({case.label}) {case.elbow}, gravity {'on' if case.gravity else 'off'}"


def _cmd_paper(args: argparse.Namespace) -> int:
    from ..paper import run_paper, table

    _precheck_outputs(args, [])
    if args.law != "double-trapezoid":
        return _paper_law(args)
    if args.knots is not None or args.no_bound:
        raise InvalidInputError("--knots and --no-bound need --law piecewise-linear")
    t0 = time.perf_counter()
    results = run_paper(accel_fraction=args.accel_fraction)
    wall = time.perf_counter() - t0
    _say(
        "The paper's four cases (Table 3) on robots/planar_2r.urdf, Table 1 taken literally,",
        f"Ta = {args.accel_fraction or 1 / 3:.4g} T. "
        "Our energies in J; the paper's in mJ as published.",
        table(results),
        f"optimised in {wall:.3f} s",
    )
    payload = None
    if args.json:
        payload = [
            {**_paper_entry(c), "result": r.to_dict(), **_provenance(args, rb)}
            for c, rb, r in results
        ]
    _say(*_write_outputs(args, [(_case_label(c), rb, r) for c, rb, r in results], payload))
    return _verdict([r for _, _, r in results])


def _paper_law(args: argparse.Namespace) -> int:
    """``paper --law L``: the comparison table; files hold the law ``L`` results."""
    from ..paper import compare_laws

    if args.accel_fraction is not None:
        raise InvalidInputError(f"--accel-fraction is not used with --law {args.law}")
    rows: list[tuple[Any, Any, dict[str, Any]]] = []
    bar = _steps(args, 4 * (3 + 2 * (not args.no_bound)), f"paper --law {args.law}")
    try:
        text = compare_laws(
            args.law, knots=args.knots, bound=not args.no_bound, results=rows, progress=bar.advance
        )
    finally:
        bar.close()
    _say(text)

    def energy(x: float) -> float | None:
        return float(x) if np.isfinite(x) else None

    payload = None
    if args.json:
        payload = [
            {
                **_paper_entry(c),
                "law": args.law,
                "result": r["law"].to_dict(),
                "paper_law": r["paper"].to_dict(),
                "reshaped": r["reshaped"].to_dict(),
                "bound_a": energy(r["bound_a"]),
                "bound_b": energy(r["bound_b"]),
                **_provenance(args, rb),
            }
            for c, rb, r in rows
        ]
    cases = [(f"{_case_label(c)}, {args.law}", rb, r["law"]) for c, rb, r in rows]
    _say(*_write_outputs(args, cases, payload))
    return _verdict([r["law"] for _, _, r in rows])


def _cmd_bound(args: argparse.Namespace) -> int:
    robot = _load(args)
    q0, q1 = _move(args, robot)
    levels = 2  # energy_bound's default: a coarse mesh, then the finest
    bar = _steps(args, 1 + levels * len(args.variant), "bound")
    try:
        return _bounds(args, robot, q0, q1, levels, bar)
    finally:
        bar.close()


def _bounds(args: argparse.Namespace, robot: Any, q0: Any, q1: Any, levels: int, bar: Any) -> int:
    """The planner's result, then each ``--variant``'s bound, printed as they come."""
    from ..bound import energy_bound
    from ..optimize import optimize

    bar.step("planner")
    res = optimize(robot, q0, q1, accel_fraction=args.accel_fraction, collision=False)
    bar.advance("planner")
    with bar.paused():
        _say(
            f"robot {robot.name!r}: E_ref = {res.energy_ref:.6g} J, planner E_opt = "
            f"{res.energy_opt:.6g} J (T = {res.duration:.6g} s)"
        )
    code = 0
    for variant in args.variant:
        bar.step(f"({variant}) mesh 1/{levels}")

        def level_done(m: Any, v: str = variant) -> None:
            bar.advance(f"({v}) mesh of {m.intervals} intervals: {m.status}")

        b = energy_bound(
            robot,
            q0,
            q1,
            variant=variant,
            accel_fraction=args.accel_fraction,
            nodes=args.nodes,
            levels=levels,
            max_iter=args.max_iter,
            callback=level_done,
            start=res if args.warm_start else None,
            collision=not args.no_collision,
            hessian=args.hessian,
        )
        avail = res.energy_ref - b.energy
        share = 100 * res.saving / avail if avail > 0 else float("nan")
        verdict = (
            f"the planner captures {share:.1f} % of the available saving"
            if b.success
            else "NOT CONVERGED: not a bound"
        )
        with bar.paused():
            _say(
                f"bound ({variant}): {b.energy:.6g} J +- {b.tolerance:.2g} J (mesh change "
                f"{b.mesh_change:+.2g} J, {b.status}, {b.wall_time:.1f} s); {verdict}"
            )
            if b.clearance_issue:
                _say(
                    f"  its motion does not keep the planner's clearance ({b.clearance_issue}): "
                    "optimistic for collision-free motions"
                )
            if not b.success:
                hint = (
                    "IPOPT stopped at its acceptable level, not its tolerance; try --hessian exact"
                    if b.status == "Solved_To_Acceptable_Level"
                    else "try a larger --max-iter"
                )
                _fail(
                    f"bound ({variant}): IPOPT did not converge ({b.status}); {b.energy:.6g} J "
                    f"is not a bound ({hint})"
                )
                code = 1
    return code


def _drive_lines(robot: Any) -> list[str]:
    """Each drive field of each joint: value, unit and a numbered source (listed after)."""
    from ..model.drives import drive_rows

    notes: dict[str, int] = {}
    lines = ["\ndrive data, joint by joint: value, unit, (source k), the sources listed below"]
    for name in robot.joint_names:
        d = robot.drives[name]
        lines.append(name)
        for field, value, unit, source in drive_rows(d):
            k = notes.setdefault(source or "not recorded", len(notes) + 1)
            extra = ""
            if field == "peak_torque" and d.joint_peak_torque is not None:
                extra = f" (= {d.joint_peak_torque:.5g} N m at the joint)"
            elif field == "rotor_inertia":
                extra = f" (kr^2 Im = {d.reflected_inertia:.4g} kg m^2 at the joint)"
            elif field == "motor_speed_limit":
                extra = f" (= {value / d.gear_ratio:.5g} rad/s at the joint)"
            lines.append(f"  {field:<18}{value:<11.6g} {unit}{extra}  (source {k})")
    lines.append("sources:")
    lines += [f"  {k}: {source}" for source, k in notes.items()]
    unknown = [n for n in robot.joint_names if not robot.drives[n].has_friction]
    if unknown:
        lines.append(
            f"no friction data for these joints: {', '.join(unknown)}: "
            "the saving is an upper estimate"
        )
    from ..optimize.result import friction_guessed, friction_guessed_line

    if guessed := friction_guessed(robot):
        lines.append(friction_guessed_line(guessed))
    return lines


def _limit_lines(robot: Any) -> list[str]:
    """``ptpopt info``'s joint limits: speed, acceleration, effort (``not given`` where none)."""
    lines = [
        "\njoint limits: speed [rad/s], acceleration [rad/s^2], effort [N m] (URDF <limit effort>)"
    ]
    w = max(len(n) for n in robot.joint_names) + 1
    for k, name in enumerate(robot.joint_names):
        acc = robot.acceleration_limit
        a = f"{acc[k]:.6g}" if acc is not None and np.isfinite(acc[k]) else "none"
        eff = robot.urdf_effort
        e = (
            f"{eff[k]:.6g}" + (" (enforced)" if robot.effort_limit is not None else "")
            if eff is not None and np.isfinite(eff[k])
            else "not given (absent or 0 in the URDF: no limit)"
        )
        lines.append(
            f"  {name:<{w}}speed {robot.velocity_limit[k]:<10.6g} acceleration {a:<10} effort {e}"
        )
    if robot.jerk_limited:
        lines.append(f"  jerk limits given for {', '.join(robot.jerk_limited)}: not honoured")
    if robot.urdf_effort is not None and robot.effort_limit is None:
        lines.append("  efforts not enforced (--effort-limits enforces them)")
    return lines


def _cmd_info(args: argparse.Namespace) -> int:
    from ..problem import build_problem

    robot = _load(args)
    _say(robot.summary())
    _say(*_drive_lines(robot))
    _say(*_limit_lines(robot))
    q0 = np.clip(np.zeros(robot.n_joints), robot.lower, robot.upper)
    q1 = np.clip(q0 + 0.5, robot.lower, robot.upper)
    prob = build_problem(robot, q0, q1)
    t = np.linspace(0, prob.duration, 6)
    q, v, a = prob.reference.at_time(t)
    tau = robot.inverse_dynamics(q, v, a)
    shape = (
        "trapezoids, Ta = T/3"
        if robot.acceleration_limit is None
        else f"synchronised trapezoids within the acceleration limits, Ta = {prob.accel_time:.4g} s"
    )
    _say(
        f"\nsample move: every joint +0.5 rad from zero, T = {prob.duration:.4g} s "
        f"({shape}); joint torques [N m], rotors included:"
    )
    w = max(12, *(len(n) + 2 for n in robot.joint_names))
    _say(f"{'t [s]':>8}" + "".join(f"{n:>{w}}" for n in robot.joint_names))
    for k in range(len(t)):
        _say(f"{t[k]:>8.4f}" + "".join(f"{x:>{w}.5g}" for x in tau[k]))
    return 0


def _cmd_robots(args: argparse.Namespace) -> int:
    from ..model.library import arm_spec
    from ..model.robot import bundled_robots

    for name, path in bundled_robots().items():
        spec = arm_spec(name)
        what = spec.description if spec else "bundled with ptpopt"
        _say(f"{name:<10}{what:<80}{path.name}")
    return 0


# --------------------------------------------------------------------------
# parser


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``ptpopt`` command."""
    parser = _Parser(
        prog="ptpopt",
        description="Energy-saving point-to-point motions at unchanged cycle time.",
    )
    parser.add_argument("--version", action="version", version=f"ptpopt {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)

    _add_optimize_parser(sub)
    _add_bound_parser(sub)
    _add_paper_parser(sub)
    add_program_parser(sub, _add_robot_args, _load)
    add_identify_parser(sub, _add_robot_args, _load)

    p = sub.add_parser("info", help="model summary and torques along a sample move")
    _add_robot_args(p)
    p.set_defaults(func=_cmd_info)

    p = sub.add_parser("robots", help="list the bundled robots")
    p.set_defaults(func=_cmd_robots)
    return parser


def _add_output_args(p: argparse.ArgumentParser, json_help: str, html_help: str) -> None:
    p.add_argument("--json", metavar="PATH", help=json_help)
    p.add_argument("--html", metavar="PATH", help=html_help)
    p.add_argument("--plots", metavar="DIR", help="write PNG figures (needs matplotlib)")


def _add_optimize_parser(sub: Any) -> None:
    p = sub.add_parser("optimize", help="optimise one move of a robot")
    _add_robot_args(p)
    _add_move_args(p)
    p.add_argument(
        "--law",
        default="double-trapezoid",
        choices=sorted(LAWS),
        help="zero-displacement law family (default: the paper's)",
    )
    p.add_argument(
        "--knots", type=int, help=f"knots of the piecewise-linear law (at most {MAX_KNOTS})"
    )
    p.add_argument(
        "--transcription-start",
        default="auto",
        choices=("auto", "on", "off"),
        help="piecewise-linear law: start from the direct transcription's optimum (IPOPT; "
        "auto: where CasADi is installed and the energy model is the paper's)",
    )
    p.add_argument(
        "--search",
        default="thorough",
        choices=("thorough", "fast"),
        help="piecewise-linear law: thorough (default; never worse than the paper's law) or "
        "fast (the direct transcription alone, checked exactly; a median 0.6-0.9 s on the "
        "ur5 and Panda moves of scripts/quality.py, longer where the clearance binds)",
    )
    p.add_argument(
        "--time-limit",
        type=_finite_float,
        metavar="SECONDS",
        help="piecewise-linear law: wall-clock budget of the search, a hand-over from the "
        "fast to the thorough search included (default: none for thorough, "
        f"{FAST_MAX_TIME:g} s for fast); when it runs out the best valid motion found is "
        "returned with status 4",
    )
    p.add_argument(
        "--reshape-bottleneck",
        action="store_true",
        help="piecewise-linear law: also reshape the bottleneck's ramps",
    )
    acc = p.add_mutually_exclusive_group()
    acc.add_argument(
        "--accel-fraction", type=_finite_float, help="Ta/T of the reference (default 1/3)"
    )
    acc.add_argument("--accel-time", type=_finite_float, help="Ta of the reference in [s]")
    _add_output_args(
        p,
        "write the whole result as JSON (with robot, URDF hash, version, options)",
        "write an offline HTML replay (meshcat)",
    )
    p.add_argument("--csv", metavar="PATH", help="write sampled reference and optimal trajectories")
    p.add_argument(
        "--dt",
        type=_finite_float,
        default=1e-3,
        help="sample time [s] of --csv, --ros-yaml and --rosbag (default 0.001; "
        f"at most {CSV_MAX_ROWS:,} CSV rows are written)",
    )
    _add_ros_args(p)
    p.add_argument(
        "--bus",
        choices=BUSES,
        default="per-motor",
        help="braking lost per motor (paper, default) or a shared DC bus",
    )
    p.add_argument(
        "--recovery",
        type=_finite_float,
        default=0.0,
        help="fraction of braking energy returned by storage (default 0)",
    )
    p.add_argument(
        "--gearbox",
        choices=GEARBOXES,
        default="paper",
        help="eta as in the paper's eq. (10), or in the direction of power flow",
    )
    p.add_argument(
        "--no-collision",
        action="store_true",
        help="do not check the returned motion for collisions",
    )
    p.add_argument("--obstacles", metavar="TOML", help="static obstacles (boxes, spheres...)")
    p.add_argument(
        "--min-clearance",
        type=_finite_float,
        default=None,
        help="smallest distance the motion keeps from collision [m] "
        "(default: ptpopt.constraints.DEFAULT_CLEARANCE, 1 mm; 0 means no contact)",
    )
    p.add_argument(
        "--meshes",
        default="auto",
        choices=MESH_MODES,
        help="meshes in the HTML replay (auto keeps files small)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(func=_cmd_optimize)


def _add_ros_args(p: argparse.ArgumentParser) -> None:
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


def _add_bound_parser(sub: Any) -> None:
    p = sub.add_parser("bound", help="energy lower bound by direct transcription (casadi)")
    _add_robot_args(p)
    _add_move_args(p)
    p.add_argument(
        "--accel-fraction", type=_finite_float, help="Ta/T of the reference (default 1/3)"
    )
    p.add_argument(
        "--variant",
        nargs="+",
        default=["a", "b"],
        choices=tuple(VARIANTS),
        help="a: bottleneck keeps its law; b: every joint free",
    )
    p.add_argument(
        "--nodes", type=int, default=BOUND_INTERVALS, help="intervals of the finest mesh"
    )
    p.add_argument(
        "--max-iter",
        type=int,
        default=500,
        help="IPOPT's iteration limit per mesh (default 500); a bound IPOPT did not "
        "converge on exits with status 1",
    )
    p.add_argument(
        "--warm-start",
        action="store_true",
        help="start IPOPT at the planner's optimum instead of the reference motion",
    )
    p.add_argument(
        "--hessian",
        default="exact",
        choices=tuple(HESSIANS),
        help="IPOPT's Hessian of the Lagrangian (default exact: batched RNEA differences)",
    )
    p.add_argument(
        "--no-collision",
        action="store_true",
        help="do not check the bound's motion for collisions (the bound has no collision "
        "constraint; by default it says when its motion comes closer than the clearance)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(func=_cmd_bound)


def _add_paper_parser(sub: Any) -> None:
    what = "the paper's four cases (Table 3), beside its published results"
    p = sub.add_parser(
        "paper",
        help=what,
        description=f"Run {what}, on the bundled planar 2R arm.",
    )
    p.add_argument(
        "--law",
        default="double-trapezoid",
        choices=sorted(LAWS),
        help="with a richer law: compare it, the reshaped bottleneck and the bounds "
        "(the files then hold that law's results)",
    )
    p.add_argument(
        "--knots", type=int, help=f"knots of the piecewise-linear law (at most {MAX_KNOTS})"
    )
    p.add_argument("--no-bound", action="store_true", help="with --law: skip the bounds")
    p.add_argument("--accel-fraction", type=_finite_float, default=None, help="Ta/T (default 1/3)")
    _add_output_args(
        p, "write all four results as JSON", "write one offline HTML page with all cases"
    )
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(func=_cmd_paper)


# --------------------------------------------------------------------------
# entry point


INTERRUPTED = 130
"""Exit status after Ctrl-C (128 + SIGINT, as a shell reports it)."""


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``ptpopt`` command; returns the exit status."""
    global _stdout_open, _report_to_stderr
    _stdout_open, _report_to_stderr = True, False
    try:
        code = _run(sys.argv[1:] if argv is None else argv)
        sys.stdout.flush()
        return code
    except BrokenPipeError:  # the reader of stdout has gone: nothing to tell it
        _silence_stdout()
        return 0
    except KeyboardInterrupt:  # Ctrl-C: every output is staged, nothing is half-written
        print("ptpopt: interrupted", file=sys.stderr)
        return INTERRUPTED
    except SystemExit:  # --help, --version, usage errors: flush quietly too
        try:
            sys.stdout.flush()
        except BrokenPipeError:
            _silence_stdout()
        raise


def _show_warning(message: Any, category: Any, *_: Any, **__: Any) -> None:
    """A warning as one line on stderr, without the source location."""
    print(f"ptpopt: warning: {message}", file=sys.stderr)


def _run(argv: Sequence[str]) -> int:
    global _report_to_stderr
    parser = build_parser()
    args = parser.parse_args(_join_negative_values(argv))
    try:
        _report_to_stderr = report_stream(args) is sys.stderr
        with warnings.catch_warnings():
            warnings.simplefilter("once", JerkLimitWarning)
            warnings.showwarning = _show_warning
            return int(args.func(args))
    except BrokenPipeError:
        raise
    except (PtpoptError, OSError) as err:
        print(f"ptpopt: error: {cli_message(str(err))}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
