"""``ptpopt program ROBOT PROGRAM.csv``: optimise a whole robot program."""

from __future__ import annotations

import argparse
import math
import sys
from typing import Any

from ..exceptions import InvalidInputError
from ..optimize.registry import LAWS
from .args import add_robot_args
from .inputs import load
from .report import report_stream


def add_parser(sub: Any) -> None:
    """Add the ``program`` subcommand to ``sub``."""
    p = sub.add_parser("program", help="optimise every move of a robot program (CSV)")
    add_robot_args(p)
    p.add_argument("program", help="CSV: one waypoint per row, columns named after the joints")
    p.add_argument("--cycle-time", type=float, help="one pass takes this long [s]: share the slack")
    p.add_argument("--brakes", action="store_true", help="brakes hold the arm while it waits")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, help="local processes (default the usable cores; "
                       "0 = this process)")  # fmt: skip
    where.add_argument("--dask", metavar="ADDRESS", help="a running Dask scheduler")
    p.add_argument("--out", metavar="PATH", help="JSON Lines, one move per line (resumes)")
    p.add_argument("--json", metavar="PATH", help="write the summary as JSON")
    p.add_argument("--csv", metavar="PATH", help="write the program's sampled trajectory")
    p.add_argument("--dt", type=float, default=1e-3, help="CSV sample time [s] (default 0.001)")
    p.add_argument("--html", metavar="PATH", help="write an HTML replay of the first moves")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.add_argument("--law", default="double-trapezoid", choices=sorted(LAWS))
    acc = p.add_mutually_exclusive_group()
    acc.add_argument("--accel-fraction", type=float, help="Ta/T of the reference (default 1/3)")
    acc.add_argument("--accel-time", type=float, help="Ta of the reference in [s]")
    p.add_argument("--no-collision", action="store_true", help="no collision check")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run ``ptpopt program``; 0 when every move succeeded, 1 otherwise."""
    from ..outputs.writers import check_target, write_json
    from ..program import optimize_program
    from ..program.engine import dask_executor
    from ..program.outputs import move_results, write_program_csv, write_program_html

    if not (math.isfinite(args.dt) and args.dt > 0):
        raise InvalidInputError(f"--dt must be a finite time > 0 s, got {args.dt}")
    if args.cycle_time is not None and not (math.isfinite(args.cycle_time) and args.cycle_time > 0):
        raise InvalidInputError(f"--cycle-time must be a finite time > 0 s, got {args.cycle_time}")
    if args.workers is not None and args.workers < 0:
        raise InvalidInputError(
            f"--workers must be 0 (this process) or a number of processes >= 1, got {args.workers}"
        )
    say = report_stream(args)
    for path in (args.json, args.csv):
        if path:
            check_target(path)
    robot = load(args)
    options: dict[str, Any] = {"law": args.law, "collision": not args.no_collision}
    for k in ("accel_fraction", "accel_time"):
        if getattr(args, k) is not None:
            options[k] = getattr(args, k)
    client = None
    executor: Any = None
    if args.dask:
        executor, client = dask_executor(args.dask)
    elif args.workers == 0:
        executor = "inline"
    try:
        res = optimize_program(
            robot, args.program, cycle_time=args.cycle_time, executor=executor,
            workers=args.workers or None, progress=None if args.quiet else "auto",
            out=args.out, brakes=args.brakes, **options,
        )  # fmt: skip
    finally:
        if client is not None:
            client.close()
    s = res.summary
    repeats = s["moves"] - s["distinct_moves"]
    note = f", {repeats} of them repeats (copied, not run again)" if repeats else ""
    print(f"robot {robot.name!r}: {s['moves']} moves{note}, cycle time {s['cycle_time']:.6g} s "
          f"(minimum {s['min_cycle_time']:.6g} s)", file=say)  # fmt: skip
    print(f"E_ref = {s['energy_ref_total']:.6g} J, E_opt = {s['energy_opt_total']:.6g} J "
          f"(holding {s['energy_hold']:.3g} J)", file=say)  # fmt: skip
    for name, b in s.get("baselines", {}).items():
        print(f"baseline {name}: {b['energy_opt_total']:.6g} J with ptpopt's moves, "
              f"{b['energy_ref_total']:.6g} J with the reference moves", file=say)  # fmt: skip
    repeats_of: dict[int, int] = {}  # a failed move's repeats are not listed one by one
    for m in res.moves:
        if not m.get("success") and "same_as" in m and m["same_as"][1] == "move":
            repeats_of[m["same_as"][0]] = repeats_of.get(m["same_as"][0], 0) + 1
    for m in res.moves:
        repeat = "same_as" in m and m["same_as"][1] == "move"
        if not m.get("success") and not repeat:
            n = repeats_of.get(m["index"], 0)
            more = f" (and its {n} repeat{'s' * (n > 1)})" if n else ""
            print(f"move {m['index']} failed: {m['message']}{more}", file=sys.stderr)
    if res.redone:
        print(f"{res.redone} journal records failed their checksum and were redone",
              file=sys.stderr)  # fmt: skip
    if args.out:
        print(f"wrote {args.out}", file=say)
    if args.json:
        write_json(args.json, s)
        print(f"wrote {args.json}", file=say)
    if args.csv or args.html:
        results = move_results(robot, res, options)
        if args.csv:
            write_program_csv(args.csv, robot, res, results, args.dt)
            print(f"wrote {args.csv}", file=say)
        if args.html:
            print(f"wrote {write_program_html(args.html, robot, res, results)}", file=say)
    return 0 if res.success else 1
