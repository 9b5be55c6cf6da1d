"""Command-line interface: ``ptpopt optimize|program|paper|info|robots``.

Errors in the input print one line on stderr and exit with status 2
(argparse's convention for usage errors); an optimisation whose result is
not a success exits with status 1.
"""

from __future__ import annotations

import argparse
import re
import sys
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from .bound import MESH_INTERVALS as BOUND_INTERVALS
from .bound import VARIANTS
from .cli_program import add_program_parser
from .energy import BUSES, GEARBOXES
from .exceptions import InvalidInputError, PtpoptError
from .optimize.registry import LAWS
from .outputs.replay import MESH_MODES
from .outputs.writers import write_csv, write_json
from .version import __version__

VALUE_OPTIONS = ("--start", "--goal", "--start-xy", "--goal-xy", "--gravity-vector")
_NUMBER_LIST = re.compile(r"^-[0-9.]")


def _join_negative_values(argv: Sequence[str]) -> list[str]:
    """Let ``--start -0.68,1.91`` work: glue a negative value to its option."""
    out: list[str] = []
    i = 0
    while i < len(argv):
        tok = argv[i]
        if tok in VALUE_OPTIONS and i + 1 < len(argv) and _NUMBER_LIST.match(argv[i + 1]):
            out.append(f"{tok}={argv[i + 1]}")
            i += 2
            continue
        out.append(tok)
        i += 1
    return out


def _floats(text: str, what: str, n: int | None = None) -> np.ndarray:
    try:
        values = np.array([float(x) for x in text.replace(" ", "").split(",") if x != ""])
    except ValueError:
        raise InvalidInputError(
            f"{what}: {text!r} is not a comma-separated list of numbers"
        ) from None
    if n is not None and values.size != n:
        raise InvalidInputError(f"{what}: expected {n} values, got {values.size} ({text!r})")
    if not np.all(np.isfinite(values)):
        raise InvalidInputError(f"{what}: values must be finite, got {text!r}")
    return values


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
    p.add_argument(
        "--rotor-model",
        choices=("exact", "armature"),
        default="exact",
        help="rotor bodies (exact, default) or reflected inertia only",
    )


def _add_move_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--start", help="start joint values [rad], comma-separated")
    p.add_argument("--goal", help="goal joint values [rad], comma-separated")
    p.add_argument("--start-xy", help="planar arms: start tip position x,y [m] in the arm's plane")
    p.add_argument("--goal-xy", help="planar arms: goal tip position x,y [m]")
    p.add_argument(
        "--elbow",
        default="righty",
        choices=("righty", "lefty", "up", "down"),
        help="planar 2R elbow solution (default righty = down)",
    )


def _load(args: argparse.Namespace) -> Any:
    from .model.robot import load_robot

    gravity: Any = args.gravity
    if getattr(args, "gravity_vector", None):
        gravity = _floats(args.gravity_vector, "--gravity-vector", 3)
    return load_robot(args.robot, gravity=gravity, drives=args.drives, rotor_model=args.rotor_model)


def _move(args: argparse.Namespace, robot: Any) -> tuple[np.ndarray, np.ndarray]:
    from .model.kinematics import planar_ik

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


def _check_dt(dt: float) -> None:
    if not (np.isfinite(dt) and dt > 0):
        raise InvalidInputError(f"--dt must be a finite time > 0 s, got {dt}")


def _cmd_optimize(args: argparse.Namespace) -> int:
    from .optimize import optimize

    _check_dt(args.dt)
    robot = _load(args)
    q0, q1 = _move(args, robot)
    from .energy import EnergyModel

    res = optimize(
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
        knots=args.knots,
        reshape_bottleneck=args.reshape_bottleneck,
    )
    print(f"robot {robot.name!r}, joints {', '.join(robot.joint_names)}")
    print(f"start [rad]: {np.array2string(res.q_start, precision=6, separator=', ')}")
    print(f"goal  [rad]: {np.array2string(res.q_goal, precision=6, separator=', ')}")
    print(res.summary())
    if args.json:
        write_json(args.json, res.to_dict())
        print(f"wrote {args.json}")
    if args.csv:
        write_csv(args.csv, robot, res, args.dt)
        print(f"wrote {args.csv}")
    _outputs(args, [(robot.name, robot, res)])
    return 0 if res.success else 1


def _outputs(args: argparse.Namespace, cases: list[tuple[str, Any, Any]]) -> None:
    if getattr(args, "html", None):
        from .outputs.replay import replay_html, replay_html_cases

        meshes = getattr(args, "meshes", "auto")
        if len(cases) == 1:
            path = replay_html(cases[0][1], cases[0][2], args.html, meshes=meshes)
        else:
            path = replay_html_cases(
                cases, args.html, title="The paper's cases (a)-(d)", meshes=meshes
            )
        print(f"wrote {path}")
    if getattr(args, "plots", None):
        from .outputs.plots import write_plots, write_plots_cases

        if len(cases) == 1:
            files = write_plots(cases[0][1], cases[0][2], args.plots)
        else:
            files = write_plots_cases(cases, args.plots)
        print(f"wrote {len(files)} figures to {args.plots}")


def _cmd_paper(args: argparse.Namespace) -> int:
    from .paper import compare_laws, run_paper, table

    if args.law != "double-trapezoid":
        print(compare_laws(args.law, knots=args.knots, bound=not args.no_bound))
        return 0

    t0 = time.perf_counter()
    results = run_paper(accel_fraction=args.accel_fraction)
    wall = time.perf_counter() - t0
    print("The paper's four cases (Table 3) on robots/planar_2r.urdf, Table 1 taken literally,")
    print(
        f"Ta = {args.accel_fraction or 1 / 3:.4g} T. "
        "Our energies in J; the paper's in mJ as published."
    )
    print(table(results))
    print(f"optimised in {wall:.3f} s")
    if args.json:
        payload = [
            {
                "case": c.label,
                "elbow": c.elbow,
                "gravity": c.gravity,
                "paper": {
                    "E_ref_mJ": c.paper_e_ref,
                    "E_opt_mJ": c.paper_e_opt,
                    "saving_percent": c.paper_saving,
                    "h1": c.paper_h1,
                    "alpha": c.paper_alpha,
                },
                "result": r.to_dict(),
            }
            for c, _, r in results
        ]
        write_json(args.json, payload)
        print(f"wrote {args.json}")
    _outputs(
        args,
        [
            (f"case ({c.label}) {c.elbow}, gravity {'on' if c.gravity else 'off'}", rb, r)
            for c, rb, r in results
        ],
    )
    return 0 if all(r.success for _, _, r in results) else 1


def _cmd_bound(args: argparse.Namespace) -> int:
    from .bound import energy_bound
    from .optimize import optimize

    robot = _load(args)
    q0, q1 = _move(args, robot)
    res = optimize(robot, q0, q1, accel_fraction=args.accel_fraction, collision=False)
    print(
        f"robot {robot.name!r}: E_ref = {res.energy_ref:.6g} J, planner E_opt = "
        f"{res.energy_opt:.6g} J (T = {res.duration:.6g} s)"
    )
    for variant in args.variant:
        b = energy_bound(
            robot, q0, q1, variant=variant, accel_fraction=args.accel_fraction, nodes=args.nodes
        )
        avail = res.energy_ref - b.energy
        share = 100 * res.saving / avail if avail > 0 else float("nan")
        print(
            f"bound ({variant}): {b.energy:.6g} J +- {b.tolerance:.2g} J "
            f"(mesh change {b.mesh_change:+.2g} J, {b.status}, {b.wall_time:.1f} s); "
            f"the planner captures {share:.1f} % of the available saving"
        )
    return 0


def _cmd_info(args: argparse.Namespace) -> int:
    from .problem import build_problem

    robot = _load(args)
    print(robot.summary())
    q0 = np.clip(np.zeros(robot.n_joints), robot.lower, robot.upper)
    q1 = np.clip(q0 + 0.5, robot.lower, robot.upper)
    prob = build_problem(robot, q0, q1)
    t = np.linspace(0, prob.duration, 6)
    q, v, a = prob.reference.at_time(t)
    tau = robot.inverse_dynamics(q, v, a)
    print(
        f"\nsample move: every joint +0.5 rad from zero, T = {prob.duration:.4g} s "
        "(trapezoids, Ta = T/3); joint torques [N m], rotors included:"
    )
    w = max(12, *(len(n) + 2 for n in robot.joint_names))
    print(f"{'t [s]':>8}" + "".join(f"{n:>{w}}" for n in robot.joint_names))
    for k in range(len(t)):
        print(f"{t[k]:>8.4f}" + "".join(f"{x:>{w}.5g}" for x in tau[k]))
    return 0


def _cmd_robots(args: argparse.Namespace) -> int:
    from .model.library import arm_spec
    from .model.robot import bundled_robots

    for name, path in bundled_robots().items():
        spec = arm_spec(name)
        what = spec.description if spec else "bundled with ptpopt"
        print(f"{name:<10}{what:<80}{path.name}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``ptpopt`` command."""
    parser = argparse.ArgumentParser(
        prog="ptpopt",
        description="Energy-saving point-to-point motions at unchanged cycle time.",
    )
    parser.add_argument("--version", action="version", version=f"ptpopt {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)

    _add_optimize_parser(sub)
    _add_bound_parser(sub)
    _add_paper_parser(sub)
    add_program_parser(sub, _add_robot_args, _load)

    p = sub.add_parser("info", help="model summary and torques along a sample move")
    _add_robot_args(p)
    p.set_defaults(func=_cmd_info)

    p = sub.add_parser("robots", help="list the bundled robots")
    p.set_defaults(func=_cmd_robots)
    return parser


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
    p.add_argument("--knots", type=int, help="knots of the piecewise-linear law")
    p.add_argument(
        "--reshape-bottleneck",
        action="store_true",
        help="piecewise-linear law: also reshape the bottleneck's ramps",
    )
    acc = p.add_mutually_exclusive_group()
    acc.add_argument("--accel-fraction", type=float, help="Ta/T of the reference (default 1/3)")
    acc.add_argument("--accel-time", type=float, help="Ta of the reference in [s]")
    p.add_argument("--json", metavar="PATH", help="write the whole result as JSON")
    p.add_argument("--csv", metavar="PATH", help="write sampled reference and optimal trajectories")
    p.add_argument("--dt", type=float, default=1e-3, help="CSV sample time [s] (default 0.001)")
    p.add_argument(
        "--bus",
        choices=BUSES,
        default="per-motor",
        help="braking lost per motor (paper, default) or a shared DC bus",
    )
    p.add_argument(
        "--recovery",
        type=float,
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
        type=float,
        default=0.0,
        help="smallest distance the motion keeps from collision [m] (default 0)",
    )
    p.add_argument("--html", metavar="PATH", help="write an offline HTML replay (meshcat)")
    p.add_argument(
        "--meshes",
        default="auto",
        choices=MESH_MODES,
        help="meshes in the HTML replay (auto keeps files small)",
    )
    p.add_argument("--plots", metavar="DIR", help="write PNG figures (needs matplotlib)")
    p.set_defaults(func=_cmd_optimize)


def _add_bound_parser(sub: Any) -> None:
    p = sub.add_parser("bound", help="energy lower bound by direct transcription (casadi)")
    _add_robot_args(p)
    _add_move_args(p)
    p.add_argument("--accel-fraction", type=float, help="Ta/T of the reference (default 1/3)")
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
    p.set_defaults(func=_cmd_bound)


def _add_paper_parser(sub: Any) -> None:
    p = sub.add_parser("paper", help="the paper's four cases, Table 4 style")
    p.add_argument(
        "--law",
        default="double-trapezoid",
        choices=sorted(LAWS),
        help="with a richer law: compare it, the reshaped bottleneck and the bounds",
    )
    p.add_argument("--knots", type=int, help="knots of the piecewise-linear law")
    p.add_argument("--no-bound", action="store_true", help="with --law: skip the bounds")
    p.add_argument("--accel-fraction", type=float, default=None, help="Ta/T (default 1/3)")
    p.add_argument("--json", metavar="PATH", help="write all four results as JSON")
    p.add_argument("--html", metavar="PATH", help="write one offline HTML page with all cases")
    p.add_argument("--plots", metavar="DIR", help="write PNG figures (needs matplotlib)")
    p.set_defaults(func=_cmd_paper)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``ptpopt`` command; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(_join_negative_values(sys.argv[1:] if argv is None else argv))
    try:
        return int(args.func(args))
    except PtpoptError as err:
        print(f"ptpopt: error: {err}", file=sys.stderr)
        return 2
    except OSError as err:
        print(f"ptpopt: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
