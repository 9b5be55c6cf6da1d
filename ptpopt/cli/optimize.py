"""``ptpopt optimize ROBOT --start ... --goal ...``: optimise one move of a robot."""

from __future__ import annotations

import argparse
import contextlib
import logging
import sys
from typing import Any

import numpy as np

from ..energy import BUSES, GEARBOXES
from ..exceptions import InvalidInputError
from ..optimize.piecewise_linear import FAST_MAX_TIME, MAX_KNOTS
from ..optimize.registry import LAWS
from ..outputs.replay import MESH_MODES
from ..outputs.ros import check_ros_points
from ..outputs.writers import CSV_MAX_ROWS, check_csv_rows
from .args import add_move_args, add_output_args, add_robot_args, add_ros_args, finite_float
from .inputs import load, move
from .outputs import precheck_outputs, provenance, write_outputs
from .report import say, verdict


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
    ``--search``, ``--time-limit`` and ``--polish-starts`` (none given: the law's defaults)."""
    start = getattr(args, "transcription_start", "auto")
    search = getattr(args, "search", "thorough")
    limit = getattr(args, "time_limit", None)
    planner = _planner(getattr(args, "polish_starts", None))
    if start == "auto" and search == "thorough" and limit is None:
        if args.knots is None and not args.reshape_bottleneck:
            if planner is None:
                return {}
            if args.law != "piecewise-linear":
                return {"law_options": planner}
        elif args.law != "piecewise-linear":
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
            **({} if planner is None else {"planner": planner}),
        )
    }


def _planner(starts: int | None) -> Any:
    """The paper's law's options for ``--polish-starts`` (``None``: not given)."""
    if starts is None:
        return None
    if starts < 1:
        raise InvalidInputError(f"--polish-starts must be an integer >= 1, got {starts}")
    from ..optimize import DoubleTrapezoidOptions

    return DoubleTrapezoidOptions(polish_starts=starts)


class _NoteHandler(logging.StreamHandler):  # type: ignore[type-arg]
    """A note on a line of its own, above a Busy line drawn at the time (``tqdm.write``)."""

    def emit(self, record: logging.LogRecord) -> None:
        from tqdm import tqdm

        try:
            tqdm.write(self.format(record), file=self.stream)
        except Exception:  # noqa: BLE001 - logging's own rule: a note never raises
            self.handleError(record)


@contextlib.contextmanager
def _notes(enabled: bool = True) -> Any:
    """Print the library's notes (INFO on the ``ptpopt`` logger, e.g. a hand-over) on stderr."""
    if not enabled:
        yield
        return
    from .. import _jit
    from ..program.progress import is_terminal

    log = logging.getLogger("ptpopt")
    handler = _NoteHandler(sys.stderr)
    handler.setFormatter(logging.Formatter("ptpopt: note: %(message)s"))
    # the first compile's note is progress, like the Busy line: on a terminal only
    handler.addFilter(
        lambda rec: rec.getMessage() != _jit.COMPILE_NOTE or is_terminal(handler.stream)
    )
    level = log.level
    log.addHandler(handler)
    log.setLevel(logging.INFO)
    try:
        yield
    finally:
        log.removeHandler(handler)
        log.setLevel(level)


def run(args: argparse.Namespace) -> int:
    from ..program.progress import Busy

    _check_dt(args.dt)
    robot = load(args)
    q0, q1 = move(args, robot)
    precheck_outputs(args, [robot])
    with Busy("optimizing", enabled=not args.quiet), _notes(enabled=not args.quiet):
        res = _optimize_one(args, robot, q0, q1)
    if args.csv:
        check_csv_rows(res, args.dt)  # before anything is printed or written
    if args.ros_yaml or args.rosbag:
        check_ros_points(res, args.dt)
    geometry = _collision_geometry(args, robot)
    say(
        f"robot {robot.name!r}, joints {', '.join(robot.joint_names)}",
        f"start [rad]: {np.array2string(res.q_start, precision=6, separator=', ')}",
        f"goal  [rad]: {np.array2string(res.q_goal, precision=6, separator=', ')}",
        res.summary(),
    )
    if geometry and geometry["visual_fallback_links"]:
        say(
            "collision check: no <collision> geometry, visual geometry used for "
            + ", ".join(geometry["visual_fallback_links"])
        )
    payload = {**res.to_dict(), **provenance(args, robot)} if args.json else None
    if payload is not None:
        payload["collision_geometry"] = geometry
    say(*write_outputs(args, [(robot.name, robot, res)], payload, csv=(robot, res)))
    return verdict([res])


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


def add_parser(sub: Any) -> None:
    p = sub.add_parser("optimize", help="optimise one move of a robot")
    add_robot_args(p)
    add_move_args(p)
    _add_law_args(p)
    acc = p.add_mutually_exclusive_group()
    acc.add_argument(
        "--accel-fraction", type=finite_float, help="Ta/T of the reference (default 1/3)"
    )
    acc.add_argument("--accel-time", type=finite_float, help="Ta of the reference in [s]")
    add_output_args(
        p,
        "write the whole result as JSON (with robot, URDF hash, version, options)",
        "write an offline HTML replay (meshcat)",
    )
    p.add_argument("--csv", metavar="PATH", help="write sampled reference and optimal trajectories")
    p.add_argument(
        "--dt",
        type=finite_float,
        default=1e-3,
        help="sample time [s] of --csv, --ros-yaml and --rosbag (default 0.001; "
        f"at most {CSV_MAX_ROWS:,} CSV rows are written)",
    )
    add_ros_args(p)
    p.add_argument(
        "--bus",
        choices=BUSES,
        default="per-motor",
        help="braking lost per motor (paper, default) or a shared DC bus",
    )
    p.add_argument(
        "--recovery",
        type=finite_float,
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
        type=finite_float,
        default=None,
        help="smallest distance the motion keeps from collision [m] "
        "(default: ptpopt.collision.DEFAULT_CLEARANCE, 1 mm; 0 means no contact)",
    )
    p.add_argument(
        "--meshes",
        default="auto",
        choices=MESH_MODES,
        help="meshes in the HTML replay (auto keeps files small)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(func=run)


def _add_law_args(p: Any) -> None:
    """The law family and its options: ``--law`` to ``--polish-starts``."""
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
        "ur5 and Panda moves of dev/quality/quality.py, longer where the clearance binds)",
    )
    p.add_argument(
        "--time-limit",
        type=finite_float,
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
    p.add_argument(
        "--polish-starts",
        type=int,
        metavar="N",
        help="the paper's law's search (also the piecewise-linear law's planner): grid "
        "minima the polish starts from (default 3 with one free joint, 1 with more); with "
        "several free joints, 2 or more also polish the best other start and keep the "
        "lower: never a higher energy, about 1.3-1.7x the time",
    )
