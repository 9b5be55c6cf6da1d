"""What one call of the paper law's objective costs, and how much of it is not the sample.

On the seeded random moves of ``dev/bench/bench_arms.py`` (seed 11), for
batches of ``K`` candidates (1: a line search's value; 13: a 6-joint
gradient by differences; 108: a row of the coarse grid, on its 2 nodes),
prints, best of ``--repeat`` and median over the moves:

- ``call``: :class:`~ptpopt.optimize.double_trapezoid.search.BatchObjective`
  called on box coordinates (its speed bounds, the laws' states, the
  torques, the integrand, the penalty), as the search calls it;
- ``sample``: the compiled torques and the compiled integrand of the same
  batch alone (:meth:`ptpopt.Robot.torques`,
  :func:`ptpopt.energy.fused.node_integrals`): the part that grows with the
  samples;
- ``rest``: the difference, everything but the torques and the integrand:
  the speed bounds, the laws' states, the numpy and Python around the
  compiled loops (a fixed cost per call, and what grows with ``K`` besides
  the sample).

Both on one thread and on the team (``ptpopt._threads``). The figures are
the machine's of the moment: compare runs made one after the other.

Run: ``python dev/bench/evaluation_cost.py [--arms ur5,panda] [--moves 6] [--repeat 200]``.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_arms import random_moves, robot_for  # noqa: E402

from ptpopt import _threads  # noqa: E402
from ptpopt.energy import fused, quadrature  # noqa: E402
from ptpopt.laws.double_trapezoid import double_trapezoid_breakpoints  # noqa: E402
from ptpopt.optimize.double_trapezoid.search import (  # noqa: E402
    COARSE_NODES,
    SEARCH_NODES,
    BatchObjective,
)
from ptpopt.optimize.double_trapezoid.states import state_function  # noqa: E402
from ptpopt.problem.constraints import has_drive_limits  # noqa: E402
from ptpopt.problem.reference import build_problem  # noqa: E402

BATCHES = ((1, SEARCH_NODES), (13, SEARCH_NODES), (108, COARSE_NODES))
"""``(candidates, nodes per piece)`` of the calls timed."""


def best(fn: Any, repeat: int) -> float:
    """Best time of ``fn()`` [s] over ``repeat`` calls (after two warm-up calls)."""
    fn()
    fn()
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def sample_part(obj: BatchObjective, alpha: np.ndarray, h1: np.ndarray, nodes: int) -> Any:
    """The compiled torques and integrand of the batch's nodes, as a callable."""
    p = obj.problem
    K = alpha.shape[0]
    T, Ta, r = p.duration, p.accel_time, p.accel_ratio
    inner = double_trapezoid_breakpoints(T, alpha, r)[..., 1:-1].reshape(K, -1)
    base = np.broadcast_to(obj.base_edges, (K, len(obj.base_edges)))
    edges = np.sort(np.concatenate([base, inner], axis=1), axis=1)
    state = state_function(
        edges, alpha, h1, T, Ta / T, r, obj.vpk, obj.q0, obj.free_index, obj.mix_added
    )
    Q = quadrature(nodes)
    lo, hi = edges[:, :-1], edges[:, 1:]
    half = 0.5 * (hi - lo)
    q, v, a = state((lo + hi)[..., None] * 0.5 + half[..., None] * Q.x)
    nj = p.robot.n_joints
    rows = [x.reshape(-1, nj) for x in (q, v, a)]

    def run() -> None:
        tau = p.robot.torques(*rows).reshape(q.shape)
        fused.node_integrals(tau, v, half, Q, obj.drives, obj.model)

    return run


def measure(robot: Any, moves: list, repeat: int, team: int) -> dict[tuple[int, int], list]:
    """Per batch: ``(call, sample)`` times [s] of each move."""
    rng = np.random.default_rng(0)
    out: dict[tuple[int, int], list] = {b: [] for b in BATCHES}
    with _threads.team_override(team):
        for q0, q1 in moves:
            problem = build_problem(robot, np.array(q0), np.array(q1))
            if not problem.free:
                continue
            obj = BatchObjective(problem, penalty=has_drive_limits(robot))
            nf = len(problem.free)
            for K, nodes in BATCHES:
                X = np.empty((K, nf, 2))
                X[..., 0] = rng.uniform(0.3, 0.7, (K, nf))
                X[..., 1] = rng.uniform(-0.6, 0.6, (K, nf))
                alpha, h1 = obj.parameters(X)
                call = best(lambda obj=obj, X=X, nodes=nodes: obj(X, nodes), repeat)
                sample = best(sample_part(obj, alpha, h1, nodes), repeat)
                out[(K, nodes)].append((call, sample))
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--arms", default="ur5,panda")
    ap.add_argument("--moves", type=int, default=6)
    ap.add_argument("--repeat", type=int, default=200)
    args = ap.parse_args(argv)
    if args.moves < 1 or args.repeat < 1:
        ap.error("--moves and --repeat must be at least 1")
    print(f"seed 11, {args.moves} moves per arm, best of {args.repeat}; median over the moves [us]")
    head = ("arm", "threads", "K", "nodes", "call", "sample", "rest")
    print("{:8s} {:>7s} {:>4s} {:>5s} {:>9s} {:>9s} {:>9s}".format(*head))
    with tempfile.TemporaryDirectory() as tmp:
        for arm in args.arms.split(","):
            robot = robot_for(arm, Path(tmp))
            moves = random_moves(robot, args.moves, 11)
            for team in sorted({1, _threads.team_size()}):
                for (K, nodes), rows in measure(robot, moves, args.repeat, team).items():
                    if not rows:  # no move with a free joint
                        print(f"{arm:8s} {team:7d} {K:4d} {nodes:5d}  (no move with a free joint)")
                        continue
                    call = statistics.median(c for c, _ in rows) * 1e6
                    sample = statistics.median(s for _, s in rows) * 1e6
                    print(
                        f"{arm:8s} {team:7d} {K:4d} {nodes:5d} "
                        f"{call:9.1f} {sample:9.1f} {call - sample:9.1f}"
                    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
