"""What one inverse-dynamics sample costs: the search's compiled one against Pinocchio's.

On random states (``q``, ``qdot`` uniform in [-2, 2], ``qddot`` too), per
arm and batch size, best of ``--repeat`` calls, in nanoseconds per sample:

- ``compiled 1``: :func:`ptpopt.model.adjoint.rnea_rows` on one thread (the
  RNEA's forward sweeps, compiled by numba);
- ``compiled 2``: the same split over two threads
  (:func:`ptpopt._threads.split`), what :meth:`Robot.torques` does when it
  measures that faster;
- ``pinocchio``: :meth:`Robot.rnea_columns` (Pinocchio's batched RNEA on the
  threads it measures faster);

and the largest difference between the compiled torques and Pinocchio's,
relative to the largest torque.

Run: ``python dev/bench/compiled_sample.py [--arms ur5,panda] [--sizes 120,1000,5000]
[--repeat 200]``.
"""

from __future__ import annotations

import argparse
import platform
import sys
import time
from collections.abc import Callable

import numpy as np

import ptpopt
from ptpopt import _jit, _threads
from ptpopt.model import adjoint


def best_ns(fn: Callable[[], None], n: int, repeat: int) -> float:
    """Best time of ``repeat`` calls of ``fn`` (after one warm-up), in ns per sample."""
    fn()
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best / n * 1e9


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--arms", default="ur5,panda")
    ap.add_argument("--sizes", default="120,1000,5000")
    ap.add_argument("--repeat", type=int, default=200)
    args = ap.parse_args(argv)
    if not _jit.enabled(6):
        print("compiled_sample: numba is not installed or PTPOPT_JIT=0", file=sys.stderr)
        return 1
    print(f"machine: {platform.machine()}, {_threads.process_team_size()} cores")
    print(f"{'arm':8s} {'batch':>6s} {'compiled 1':>11s} {'compiled 2':>11s} {'pinocchio':>10s} "
          f"{'rel. diff':>9s}")  # fmt: skip
    rng = np.random.default_rng(0)
    for arm in args.arms.split(","):
        robot = ptpopt.load_robot(arm)
        A = adjoint.arrays(robot.model)
        if A is None:
            print(f"{arm:8s} (a joint is not revolute: no compiled sample)")
            continue
        for n in (int(x) for x in args.sizes.split(",")):
            q, v, a = (rng.uniform(-2, 2, (n, robot.n_joints)) for _ in range(3))
            out = np.empty((n, robot.n_joints))

            def fill(lo: int, hi: int, q=q, v=v, a=a, out=out, A=A) -> None:
                adjoint.rnea_rows(A, q, v, a, out, lo, hi)

            cols = [np.asfortranarray(x.T) for x in (q, v, a)]
            one = best_ns(lambda n=n, fill=fill: _threads.split(n, 1, fill), n, args.repeat)
            two = best_ns(lambda n=n, fill=fill: _threads.split(n, 2, fill), n, args.repeat)
            pin = best_ns(lambda r=robot, c=cols: r.rnea_columns(*c), n, args.repeat)
            ref = robot.rnea_columns(*cols).T
            err = np.abs(out - ref).max() / np.abs(ref).max()
            print(f"{arm:8s} {n:6d} {one:11.0f} {two:11.0f} {pin:10.0f} {err:9.1e}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
