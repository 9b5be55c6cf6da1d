"""Where one move's time goes: cProfile of ``optimize()`` plus the RNEA work it asked for.

Draws the same seeded random moves as ``dev/bench/bench_arms.py`` (seed 11,
each joint in 20-80 % of its range), warms up on the chosen move, then
profiles one ``optimize()`` call with default options. Prints the wall time,
status, evaluations, how many inverse-dynamics samples (``rnea_columns``
columns) it computed, the returned parameters and the top functions.

Run: ``python dev/bench/profile_move.py ARM INDEX [--sort tottime|cumulative] [--top 30]``,
e.g. ``python dev/bench/profile_move.py ur5 7 --sort tottime``.
"""

from __future__ import annotations

import argparse
import cProfile
import io
import pstats
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import bench_arms  # noqa: E402

import ptpopt  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    """Profile one move and print the figures."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("arm", help="ur5, panda, ... or chainN")
    ap.add_argument("index", type=int, help="move index in bench_arms.py's seeded list")
    ap.add_argument("--sort", default="cumulative")
    ap.add_argument("--top", type=int, default=30)
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        robot = bench_arms.robot_for(args.arm, Path(tmp))
        q0, q1 = bench_arms.random_moves(robot, args.index + 1, 11)[args.index]
        ptpopt.optimize(robot, q0, q1)  # warm-up: pools, caches, imports
        counted = {"calls": 0, "samples": 0}
        rnea = type(robot).rnea_columns

        def counting(self, q, v, a):  # type: ignore[no-untyped-def]
            counted["calls"] += 1
            counted["samples"] += q.shape[1]
            return rnea(self, q, v, a)

        type(robot).rnea_columns = counting  # type: ignore[method-assign]
        prof = cProfile.Profile()
        t0 = time.perf_counter()
        prof.enable()
        res = ptpopt.optimize(robot, q0, q1)
        prof.disable()
        wall = time.perf_counter() - t0
        type(robot).rnea_columns = rnea  # type: ignore[method-assign]
    print(
        f"{args.arm} move {args.index}: {wall:.3f} s (profiled), status {int(res.status)}, "
        f"nfev {res.nfev}, nit {res.nit}, saving {res.saving_percent:.2f} %, "
        f"RNEA calls {counted['calls']}, samples {counted['samples']}"
    )
    print(res.message)
    print(f"certificate: {res.certificate}")
    for p in res.parameters:
        print(f"  {p.joint}: alpha/T {p.alpha / res.duration:.4f}, h1 {p.h1:+.5f} rad/s")
    out = io.StringIO()
    pstats.Stats(prof, stream=out).sort_stats(args.sort).print_stats(args.top)
    print(out.getvalue())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
