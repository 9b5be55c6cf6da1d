"""How often the paper law's SQP polish stalls in its line search, and where.

The active-set polish (``ptpopt/optimize/double_trapezoid/active_set.py``)
runs SciPy's SLSQP in each order cell. SLSQP asks for one function value per
trial step of its line search and one gradient per iteration; a line search
that backtracks many times (up to ten) costs as many single-candidate calls
of the objective. This script runs the seeded random moves of
``dev/bench/bench_arms.py`` (seed 11) and prints, per move:

- ``values`` and ``gradients``: the function values (not cached) and the
  gradients its SLSQP runs asked for, and their ratio;
- ``stalls``: iterations whose line search took at least ``--stall`` values
  (an iteration's values are counted up to its next gradient or the end of
  its run);
- ``at a kink``: of those, the ones that started within ``--tol`` (in units
  of ``T``) of a kink the order cell does not hold as a wall, two added
  laws' breakpoints meeting (``Breakpoints.cell(cross=True)``), while the
  cell's own nearest wall is farther than that.

It only counts: the search runs as it always does (same results). Stalls at
such kinks are what makes the Panda's polish expensive (see
``docs/performance.md``).

Run: ``python dev/bench/line_search.py [--arms panda] [--moves 4] [--stall 8] [--tol 1e-6]``.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_arms import random_moves, robot_for  # noqa: E402

from ptpopt import optimize  # noqa: E402
from ptpopt.optimize.double_trapezoid import active_set  # noqa: E402


class Counter:
    """Counts the values, gradients and stalls of each SLSQP run of the active-set polish.

    ``active_set.slsqp_polish`` is wrapped, so only its runs count (not the KKT
    check's gradient, nor the clearance polish); an iteration's values are
    closed at the next gradient or when its run ends (a line search that ends
    a run counts too), and judged against the cell of that run.
    """

    def __init__(self, stall: int, tol: float) -> None:
        self.stall, self.tol = stall, tol
        self.values = self.gradients = self.stalls = self.at_kink = 0
        self.inside = False  # within an SLSQP run of the polish
        self.since = 0  # values since the run's last gradient
        self.last: tuple[Any, np.ndarray, Any] | None = None  # (objective, point, cell) there

    def install(self) -> tuple[Any, Any, Any]:
        """Wrap the polish's SLSQP runs and its objective; returns the originals."""
        fun, grad = active_set.ScaledObjective.fun, active_set.ScaledObjective.grad
        polish = active_set.slsqp_polish
        counter = self

        def counted_fun(sobj: Any, z: np.ndarray) -> float:
            if counter.inside and z.tobytes() not in sobj._cache:
                counter.values += 1
                counter.since += 1
            return float(fun(sobj, z))

        def counted_grad(sobj: Any, z: np.ndarray) -> np.ndarray:
            if counter.inside:
                counter.gradients += 1
                counter.close()
                cell = None if sobj.cell is None else sobj.cell.copy()
                counter.last = (sobj, z.copy(), cell)
            return grad(sobj, z)  # type: ignore[no-any-return]

        def counted_polish(*args: Any, **kwargs: Any) -> Any:
            counter.inside, counter.since, counter.last = True, 0, None
            try:
                return polish(*args, **kwargs)
            finally:
                counter.close()
                counter.inside = False

        active_set.ScaledObjective.fun = counted_fun  # type: ignore[method-assign]
        active_set.ScaledObjective.grad = counted_grad  # type: ignore[method-assign]
        active_set.slsqp_polish = counted_polish
        return fun, grad, polish

    @staticmethod
    def uninstall(originals: tuple[Any, Any, Any]) -> None:
        """Put the originals of :meth:`install` back."""
        fun, grad, polish = originals
        active_set.ScaledObjective.fun = fun  # type: ignore[method-assign]
        active_set.ScaledObjective.grad = grad  # type: ignore[method-assign]
        active_set.slsqp_polish = polish

    def close(self) -> None:
        """End the current iteration: a stall if its line search took ``stall`` values."""
        if self.since >= self.stall and self.last is not None:
            self.stalls += 1
            self.at_kink += self.kink_not_a_wall(*self.last)
        self.since = 0

    def kink_not_a_wall(self, sobj: Any, z: np.ndarray, cell: Any) -> bool:
        """Whether ``z`` sits on two added laws' breakpoints meeting, away from its cell's walls."""
        nf = len(sobj.cons.vlim)
        a = np.clip(z[:nf], *active_set.ALPHA_RANGE)
        bps = active_set.Breakpoints.of(sobj.obj.problem)
        every = np.abs(active_set.order_values(bps.cell(a, cross=True), a)).min()
        own = (
            np.abs(active_set.order_values(cell, a)).min()
            if cell is not None and len(cell)
            else np.inf
        )
        return bool(every < self.tol <= own)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--arms", default="ur5,panda")
    ap.add_argument("--moves", type=int, default=4)
    ap.add_argument("--seed", type=int, default=11)
    ap.add_argument("--stall", type=int, default=8, help="values in one iteration that count")
    ap.add_argument("--tol", type=float, default=1e-6, help="distance to a kink [T]")
    args = ap.parse_args(argv)
    counter = Counter(args.stall, args.tol)
    originals = counter.install()
    stall, tol = args.stall, args.tol
    print(f"seed {args.seed}; a stall: a line search of >= {stall} values; kink within {tol:g} T")
    head = ("arm", "move", "status", "values", "gradients", "ratio", "stalls", "at a kink")
    print("{:8s} {:>4s} {:>6s} {:>7s} {:>9s} {:>6s} {:>6s} {:>9s}".format(*head))
    totals = [0, 0, 0, 0]
    try:
        with tempfile.TemporaryDirectory() as tmp:
            for arm in args.arms.split(","):
                robot = robot_for(arm, Path(tmp))
                for k, (q0, q1) in enumerate(random_moves(robot, args.moves, args.seed)):
                    before = (counter.values, counter.gradients, counter.stalls, counter.at_kink)
                    res = optimize(robot, q0, q1)
                    now = (counter.values, counter.gradients, counter.stalls, counter.at_kink)
                    v, g, s, n = (b - a for a, b in zip(before, now))
                    totals = [t + x for t, x in zip(totals, (v, g, s, n))]
                    ratio = f"{v / g:6.2f}" if g else f"{'-':>6s}"
                    print(
                        f"{arm:8s} {k:4d} {int(res.status):6d} {v:7d} {g:9d} {ratio} {s:6d} {n:9d}"
                    )
    finally:
        Counter.uninstall(originals)
    v, g, s, n = totals
    per = v / max(g, 1)
    print(f"all: {v} values, {g} gradients ({per:.2f} per gradient), {s} stalls, {n} at a kink")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
