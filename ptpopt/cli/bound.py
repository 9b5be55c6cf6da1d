"""``ptpopt bound ROBOT --start ... --goal ...``: the energy lower bound of a move."""

from __future__ import annotations

import argparse
from typing import Any

from ..bound import HESSIANS, VARIANTS
from ..bound import MESH_INTERVALS as BOUND_INTERVALS
from .args import add_move_args, add_robot_args, finite_float
from .inputs import load, move
from .report import fail, progress_bar, say


def run(args: argparse.Namespace) -> int:
    robot = load(args)
    q0, q1 = move(args, robot)
    levels = 2  # energy_bound's default: a coarse mesh, then the finest
    bar = progress_bar(args, 1 + levels * len(args.variant), "bound")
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
        say(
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
            say(
                f"bound ({variant}): {b.energy:.6g} J +- {b.tolerance:.2g} J (mesh change "
                f"{b.mesh_change:+.2g} J, {b.status}, {b.wall_time:.1f} s); {verdict}"
            )
            if b.clearance_issue:
                say(
                    f"  its motion does not keep the planner's clearance ({b.clearance_issue}): "
                    "optimistic for collision-free motions"
                )
            if not b.success:
                hint = (
                    "IPOPT stopped at its acceptable level, not its tolerance; try --hessian exact"
                    if b.status == "Solved_To_Acceptable_Level"
                    else "try a larger --max-iter"
                )
                fail(
                    f"bound ({variant}): IPOPT did not converge ({b.status}); {b.energy:.6g} J "
                    f"is not a bound ({hint})"
                )
                code = 1
    return code


def add_parser(sub: Any) -> None:
    p = sub.add_parser("bound", help="energy lower bound by direct transcription (casadi)")
    add_robot_args(p)
    add_move_args(p)
    p.add_argument(
        "--accel-fraction", type=finite_float, help="Ta/T of the reference (default 1/3)"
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
        help="IPOPT's Hessian of the Lagrangian (default exact: from the RNEA's exact gradient)",
    )
    p.add_argument(
        "--no-collision",
        action="store_true",
        help="do not check the bound's motion for collisions (the bound has no collision "
        "constraint; by default it says when its motion comes closer than the clearance)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(func=run)
