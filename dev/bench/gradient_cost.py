"""What one gradient of the paper law's search costs: exact against differences.

On the seeded random moves of ``dev/bench/bench_arms.py`` (seed 11), at
random points of each move's box (``a`` in 0.3-0.7, ``u`` in -0.6-0.6), this
times, best of ``--repeat``:

- ``differences``: the polish's one-sided differences, one batched
  evaluation of ``1 + 2 n_free`` candidates on 4 nodes per piece (what the
  search runs by default);
- ``exact``: the value and its exact gradient as the polish asks for them,
  :meth:`~ptpopt.optimize.double_trapezoid.search.BatchObjective.value_and_gradient_ah`
  (one motion, the RNEA's vector-Jacobian product:
  :func:`ptpopt.optimize.double_trapezoid.gradient.energy_gradient`);
- ``one value``: a single candidate's energy, the floor of either;
- of the exact gradient's time, the shares spent in the positive part's
  weights (:func:`ptpopt.energy.fused.positive_part_weights` where the
  compiled loops run, else the numpy
  :func:`ptpopt.energy.quadrature.positive_part_weights`) and in the other
  compiled loops (the RNEA and its vector-Jacobian product);

and prints the medians over the points, with the largest difference
between the two gradients (relative, in ``(alpha, h1)``; the differences'
own error is about their step, 1e-7 of the scale).

Run: ``python dev/bench/gradient_cost.py [--arms ur5,panda] [--moves 6] [--points 3]``.
"""

from __future__ import annotations

import argparse
import importlib
import math
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_arms import best_time, random_moves, robot_for  # noqa: E402

from ptpopt import _jit  # noqa: E402
from ptpopt.energy import gradient as egrad  # noqa: E402
from ptpopt.optimize.double_trapezoid.gradient import energy_gradient  # noqa: E402
from ptpopt.optimize.double_trapezoid.search import SEARCH_NODES, BatchObjective  # noqa: E402
from ptpopt.problem.reference import build_problem  # noqa: E402

_CALLERS = [
    importlib.import_module(name)
    for name in (
        "ptpopt._jit",
        "ptpopt.model.adjoint",
        "ptpopt.energy.fused",
        "ptpopt.optimize.double_trapezoid.states",
        "ptpopt.optimize.double_trapezoid.gradient",
    )  # fmt: skip
]
"""The modules whose compiled calls go through ``_jit.call`` (timed by :func:`_shares`)."""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--arms", default="ur5,panda")
    ap.add_argument("--moves", type=int, default=6)
    ap.add_argument("--points", type=int, default=3)
    ap.add_argument("--repeat", type=int, default=20)
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    head = ("arm", "points", "differences", "exact", "one value", "agree", "weights", "compiled")
    print("{:8s} {:>6s} {:>12s} {:>9s} {:>10s} {:>8s} {:>8s} {:>9s}".format(*head))
    with tempfile.TemporaryDirectory() as tmp:
        for arm in args.arms.split(","):
            robot = robot_for(arm, Path(tmp))
            rows: list[tuple[float, ...]] = []
            worst = 0.0
            for q0, q1 in random_moves(robot, args.moves, 11):
                prob = build_problem(robot, q0, q1)
                if not prob.free:
                    continue
                obj = BatchObjective(prob)
                nf = len(prob.free)
                for _ in range(args.points):
                    X = np.stack([rng.uniform(0.3, 0.7, nf), rng.uniform(-0.6, 0.6, nf)], -1)
                    alpha, h1 = obj.parameters(X[None])
                    exact = energy_gradient(obj, alpha, h1, SEARCH_NODES)
                    if exact is None:
                        continue
                    rows.append(_times(obj, X, alpha, h1, args.repeat))
                    worst = max(worst, _agreement(obj, alpha, h1, np.stack(exact)))
            med = [statistics.median(c) for c in zip(*rows)] if rows else [math.nan] * 5
            print(
                f"{arm:8s} {len(rows):6d} {med[0] * 1e6:10.0f}us {med[1] * 1e6:7.0f}us "
                f"{med[2] * 1e6:8.0f}us {worst:8.1e} {med[3]:7.0%} {med[4]:8.0%}"
            )


def _times(
    obj: Any, X: np.ndarray, alpha: np.ndarray, h1: np.ndarray, repeat: int
) -> tuple[float, ...]:
    """Seconds of the differences' batch, the exact gradient with its value, one value;
    the exact gradient's shares in the positive part's weights and the compiled loops."""
    Z = np.repeat(X[None], 1 + 2 * X.shape[0], axis=0)

    def exact() -> None:
        obj.value_and_gradient_ah(alpha, h1, SEARCH_NODES)

    times = (
        best_time(lambda: obj(Z, SEARCH_NODES), repeat),
        best_time(exact, repeat),
        best_time(lambda: obj.energy_ah(alpha, h1, SEARCH_NODES), repeat),
    )
    return (*times, *_shares(lambda: energy_gradient(obj, alpha, h1, SEARCH_NODES), repeat))


def _shares(fn: Any, repeat: int) -> tuple[float, float]:
    """Fractions of ``fn``'s time in the positive part's weights (numpy's or the compiled
    twin, whichever runs) and in the other compiled calls."""
    spent = {"weights": 0.0, "compiled": 0.0, "inside": False}
    real_np, real_fused, real_call = (
        egrad.positive_part_weights, egrad.fused.positive_part_weights, _jit.call,
    )  # fmt: skip

    def timed_weights(real: Any) -> Any:
        def weights(*a: Any) -> Any:
            t0 = time.perf_counter()
            spent["inside"] = True
            try:
                return real(*a)
            finally:
                spent["inside"] = False
                spent["weights"] += time.perf_counter() - t0

        return weights

    def call(f: Any, *a: Any) -> Any:
        t0 = time.perf_counter()
        try:
            return real_call(f, *a)
        finally:
            if not spent["inside"]:
                spent["compiled"] += time.perf_counter() - t0

    mods = [m for m in _CALLERS if getattr(m, "call", None) is real_call]
    egrad.positive_part_weights = timed_weights(real_np)
    egrad.fused.positive_part_weights = timed_weights(real_fused)
    for m in mods:
        m.call = call
    try:
        t0 = time.perf_counter()
        for _ in range(repeat):
            fn()
        total = time.perf_counter() - t0
    finally:
        egrad.positive_part_weights, egrad.fused.positive_part_weights = real_np, real_fused
        for m in mods:
            m.call = real_call
    return spent["weights"] / total, spent["compiled"] / total


def _agreement(obj: Any, alpha: np.ndarray, h1: np.ndarray, exact: np.ndarray) -> float:
    """Largest relative difference to central differences of the objective (step 1e-6)."""
    ref = np.zeros_like(exact)
    for k, (x, step) in enumerate(((alpha, 1e-6 * obj.problem.duration), (h1, 1e-6))):
        for f in range(x.shape[1]):
            up, down = x.copy(), x.copy()
            up[0, f] += step
            down[0, f] -= step
            pair = ((up, h1), (down, h1)) if k == 0 else ((alpha, up), (alpha, down))
            e = [obj.energy_ah(*p, SEARCH_NODES)[0] for p in pair]
            ref[k, f] = (e[0] - e[1]) / (2 * step)
    return float(np.abs(exact - ref).max() / np.abs(ref).max())


if __name__ == "__main__":
    main()
