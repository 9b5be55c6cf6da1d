"""Program benchmark (issue 12): throughput of 1 and 2 local workers and Dask; slack.

1. A seeded UR5 program of ``--moves`` moves (each joint uniform in 20-80 %
   of its range) is optimised with default options (collision check on)
   through a local spawn pool of 1 and of 2 workers, and through a Dask
   ``LocalCluster`` (2 worker processes, 1 thread each, loopback). Printed:
   moves per second (wall time of ``optimize_program``, pool start-up
   included; the Dask cluster's start-up excluded), the speed-up of 2 workers
   over 1, Dask over the local pool, the peak resident memory of a worker,
   whether the energies are bit-identical across executors, and the time
   10^4 moves would take at the 2-worker rate (a linear extrapolation).
2. A seeded 20-waypoint UR5 program with 25 % slack over its minimum cycle
   time: the totals of ``dwell_at_end``, ``uniform_override`` and ptpopt.

With ``--cycle N`` the program of section 1 is a cell's cycle instead: ``N``
seeded waypoints visited in turn and back to the first, repeated until
``--moves`` moves (a real cell's program repeats its cycle; each distinct
move is optimised once).

Run: ``python dev/bench/bench_program.py [--moves 1000] [--cycle N]
[--slack-waypoints 20] [--seed 12] [--no-dask] [--json out.json]``.
"""

from __future__ import annotations

import argparse
import json
import platform
import resource
import sys
import time
from typing import Any

import numpy as np

import ptpopt
from ptpopt.program import RobotSpec, local_pool, optimize_program


def seeded_program(robot: ptpopt.Robot, n_waypoints: int, seed: int) -> np.ndarray:
    """Waypoints with each joint uniform in 20-80 % of its range ([-pi, pi] if unbounded)."""
    rng = np.random.default_rng(seed)
    lo = np.where(np.isfinite(robot.lower), robot.lower, -np.pi)
    hi = np.where(np.isfinite(robot.upper), robot.upper, np.pi)
    return lo + (hi - lo) * rng.uniform(0.2, 0.8, (n_waypoints, robot.n_joints))


def _worker_rss(_: Any = None) -> int:
    time.sleep(0.2)  # so that each worker takes one of these
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss  # [KiB] on Linux


def run_local(robot: ptpopt.Robot, wps: np.ndarray, workers: int) -> dict[str, Any]:
    """The program through a local pool of ``workers``; rate and peak worker memory."""
    pool = local_pool(RobotSpec.of(robot), workers)
    t0 = time.perf_counter()
    res = optimize_program(robot, wps, executor=pool)
    wall = time.perf_counter() - t0
    rss = max(pool.map(_worker_rss, range(2 * workers)))
    pool.shutdown()
    return {"wall": wall, "rate": len(res.moves) / wall, "rss_mib": rss / 1024,
            "energies": [m["energy_opt"] for m in res.moves]}  # fmt: skip


def run_dask(robot: ptpopt.Robot, wps: np.ndarray) -> dict[str, Any] | None:
    """The program through a local Dask cluster of 2 processes."""
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        print("distributed is not installed: pip install 'ptpopt[dask]'")
        return None
    with (
        LocalCluster(n_workers=2, processes=True, threads_per_worker=1, host="127.0.0.1",
                     dashboard_address=None) as cluster,
        Client(cluster) as client,
    ):  # fmt: skip
        t0 = time.perf_counter()
        res = optimize_program(robot, wps, executor=client.get_executor())
        wall = time.perf_counter() - t0
        rss = max(client.run(_worker_rss).values())
    return {"wall": wall, "rate": len(res.moves) / wall, "rss_mib": rss / 1024,
            "energies": [m["energy_opt"] for m in res.moves]}  # fmt: skip


def cyclic_program(robot: ptpopt.Robot, n_cycle: int, moves: int, seed: int) -> np.ndarray:
    """``moves + 1`` waypoints: ``n_cycle`` seeded ones in turn, back to the first, repeated."""
    cell = seeded_program(robot, n_cycle, seed)
    return cell[np.arange(moves + 1) % n_cycle]


def throughput(robot: ptpopt.Robot, args: argparse.Namespace) -> dict[str, Any]:
    if args.cycle:
        wps = cyclic_program(robot, args.cycle, args.moves, args.seed)
        print(f"a cycle of {args.cycle} waypoints ({args.cycle} distinct moves), "
              f"{args.moves} moves")  # fmt: skip
    else:
        wps = seeded_program(robot, args.moves + 1, args.seed)
    runs: dict[str, Any] = {}
    for n in (1, 2):
        runs[f"local{n}"] = run_local(robot, wps, n)
        r = runs[f"local{n}"]
        print(
            f"local pool, {n} worker(s): {args.moves} moves in {r['wall']:.1f} s = "
            f"{r['rate']:.3f} moves/s, peak worker memory {r['rss_mib']:.0f} MiB",
            flush=True,
        )
    if not args.no_dask:
        r = run_dask(robot, wps)
        if r is not None:
            runs["dask2"] = r
            print(
                f"dask LocalCluster, 2 workers: {r['wall']:.1f} s = {r['rate']:.3f} moves/s, "
                f"peak worker memory {r['rss_mib']:.0f} MiB",
                flush=True,
            )
    speedup = runs["local2"]["rate"] / runs["local1"]["rate"]
    print(f"speed-up 2 workers / 1: {speedup:.2f}x (target >= 1.8x)")
    if "dask2" in runs:
        rel = runs["dask2"]["rate"] / runs["local2"]["rate"]
        print(f"dask / local pool (2 workers each): {rel:.2f} (target within 15 %)")
    same = all(r["energies"] == runs["local1"]["energies"] for r in runs.values())
    print(f"energies bit-identical across executors: {same}")
    t4 = 1e4 / runs["local2"]["rate"]
    print(f"extrapolated 10^4 moves at the 2-worker rate: {t4 / 60:.1f} min (target < 10 min)")
    return {"runs": {k: {x: y for x, y in v.items() if x != "energies"} for k, v in runs.items()},
            "speedup": speedup, "identical": same, "extrapolated_1e4_s": t4,
            "energies": runs["local1"]["energies"]}  # fmt: skip


def slack(robot: ptpopt.Robot, args: argparse.Namespace) -> dict[str, Any]:
    wps = seeded_program(robot, args.slack_waypoints, args.seed + 1)
    base = optimize_program(robot, wps[:2], executor="inline")  # warm-up (imports)
    del base
    from ptpopt.program import read_program

    t_min = float(read_program(robot, wps).min_duration.sum())
    t0 = time.perf_counter()
    res = optimize_program(robot, wps, cycle_time=(1 + args.slack) * t_min, workers=2)
    wall = time.perf_counter() - t0
    s = res.summary
    print(
        f"\n{args.slack_waypoints}-waypoint program, minimum cycle {t_min:.3f} s, "
        f"cycle time {s['cycle_time']:.3f} s ({100 * args.slack:.0f} % slack), {wall:.0f} s:"
    )
    rows = [(k, v["energy_opt_total"], v["energy_ref_total"]) for k, v in s["baselines"].items()]
    rows.append(("ptpopt", s["energy_opt_total"], s["energy_ref_total"]))
    print(f"{'':<18}{'ptpopt moves [J]':>18}{'reference moves [J]':>21}")
    for name, e_opt, e_ref in rows:
        print(f"{name:<18}{e_opt:>18.4f}{e_ref:>21.4f}")
    for name, e_opt, e_ref in rows[:2]:
        e = s["energy_opt_total"]
        print(
            f"ptpopt vs {name}: {e_opt - e:.4f} J less ({100 * (1 - e / e_opt):.2f} % of its "
            f"total with ptpopt's moves, {100 * (1 - e / e_ref):.2f} % with the reference's)"
        )
    return {"summary": s, "wall": wall}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--moves", type=int, default=1000)
    p.add_argument(
        "--cycle",
        type=int,
        default=0,
        metavar="N",
        help="the program repeats a cycle of N waypoints (default: all distinct)",
    )
    p.add_argument("--slack-waypoints", type=int, default=20)
    p.add_argument("--slack", type=float, default=0.25)
    p.add_argument("--seed", type=int, default=12)
    p.add_argument("--no-dask", action="store_true")
    p.add_argument("--no-throughput", action="store_true")
    p.add_argument("--json", metavar="PATH")
    args = p.parse_args(argv)
    robot = ptpopt.load_robot("ur5")
    print(f"ptpopt {ptpopt.__version__}, python {platform.python_version()}, seed {args.seed}, "
          f"{len(__import__('os').sched_getaffinity(0))} usable cores")  # fmt: skip
    if args.cycle == 1 or args.cycle < 0:
        p.error("--cycle must be at least 2 waypoints")
    out: dict[str, Any] = {"seed": args.seed, "moves": args.moves, "cycle": args.cycle}
    if not args.no_throughput:
        out["throughput"] = throughput(robot, args)
    if args.slack_waypoints >= 2:
        out["slack"] = slack(robot, args)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
