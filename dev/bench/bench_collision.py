"""Collision-check benchmark (issues 11 and 13): time of one trajectory check.

For each arm, ``--moves`` seeded random moves are drawn with
``dev/bench/bench_arms.py``'s ``random_moves`` (every joint uniform in 20-80 %
of its range; seed printed). Each move gives two trajectories: the reference
and a perturbed one (every free joint's double trapezoid at ``alpha = T/2``
with ``h1`` at 90 % of its feasible bound, the sign drawn from the seed),
the kind of motion the optimiser validates. The script prints, per arm:

- the time to build the :class:`~ptpopt.collision.CollisionChecker` (and, when
  the checker cache exists, the time to get it again);
- the median, p90, max and total wall time (and total process CPU time,
  steadier on a shared machine) of ``check_trajectory`` with its default
  arguments and the margin ``--margin`` (default 1 mm), best of
  ``--repeat``, and the number of distance evaluations (samples) it made;
- how many trajectories it found collision-free.

Run it on two versions to compare (``PYTHONPATH=<tree> python
dev/bench/bench_collision.py [--moves 20] [--seed 11] [--arms ur5,panda]``):
it uses only the API that both the sampling check and the certified check
have.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_arms import random_moves  # noqa: E402

import ptpopt  # noqa: E402
from ptpopt import load_robot  # noqa: E402
from ptpopt.collision import CollisionChecker  # noqa: E402
from ptpopt.exceptions import PtpoptError  # noqa: E402
from ptpopt.problem import build_problem  # noqa: E402


def perturbed(problem, rng):
    """Every free joint's added law at alpha = T/2, h1 at 90 % of a bound."""
    if not problem.free:
        return None
    alpha = np.full(len(problem.free), 0.5 * problem.duration)
    lb, ub = problem.h1_bounds(list(problem.free), alpha)
    sign = rng.choice([-1.0, 1.0], len(problem.free))
    h1 = 0.9 * np.where(sign > 0, ub, lb)
    return problem.trajectory(alpha, h1)


def trajectories(robot, moves, seed):
    rng = np.random.default_rng(seed + 1)
    out = []
    for q0, q1 in random_moves(robot, moves, seed):
        try:
            problem = build_problem(robot, q0, q1)
        except PtpoptError:
            continue
        out.append(("reference", problem.reference))
        p = perturbed(problem, rng)
        if p is not None:
            out.append(("perturbed", p))
    return out


def bench_arm(name, moves, seed, margin, repeat):
    robot = load_robot(name)
    t0 = time.perf_counter()
    checker = CollisionChecker(robot, margin=margin)
    build = time.perf_counter() - t0
    again = None
    cached = getattr(CollisionChecker, "for_robot", None)
    if cached is not None:
        cached(robot)
        t0 = time.perf_counter()
        cached(robot)
        again = time.perf_counter() - t0
    trajs = trajectories(robot, moves, seed)
    walls, cpus, samples, free = [], [], [], 0
    for _, traj in trajs:
        checker.check_trajectory(traj)  # warm
        best, best_cpu = float("inf"), float("inf")
        for _ in range(repeat):
            t0, c0 = time.perf_counter(), time.process_time()
            check = checker.check_trajectory(traj)
            best = min(best, time.perf_counter() - t0)
            best_cpu = min(best_cpu, time.process_time() - c0)
        walls.append(best)
        cpus.append(best_cpu)
        samples.append(len(check.times))
        free += bool(check.collision_free)
    walls_ms = np.array(walls) * 1e3
    line = (
        f"{name:6s} {len(trajs):3d} trajectories ({checker.n_pairs} pairs): "
        f"median {statistics.median(walls_ms):7.2f} ms, "
        f"p90 {np.percentile(walls_ms, 90):7.2f} ms, max {walls_ms.max():7.2f} ms, "
        f"total {walls_ms.sum():8.1f} ms (CPU {sum(cpus) * 1e3:.1f} ms); "
        f"samples median {int(statistics.median(samples))}, "
        f"max {max(samples)}; collision-free {free}/{len(trajs)}; "
        f"checker build {build * 1e3:.1f} ms"
    )
    if again is not None:
        line += f", cached {again * 1e6:.1f} us"
    print(line, flush=True)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--moves", type=int, default=20)
    parser.add_argument("--seed", type=int, default=11)
    parser.add_argument("--arms", default="ur5,panda")
    parser.add_argument("--margin", type=float, default=1e-3, help="[m]")
    parser.add_argument("--repeat", type=int, default=3, help="best of N per trajectory")
    args = parser.parse_args(argv)
    print(
        f"ptpopt {ptpopt.__version__} from {Path(ptpopt.__file__).parent}; seed {args.seed}, "
        f"{args.moves} moves per arm, margin {args.margin:g} m, best of {args.repeat}"
    )
    for name in args.arms.split(","):
        bench_arm(name, args.moves, args.seed, args.margin, args.repeat)


if __name__ == "__main__":
    main()
