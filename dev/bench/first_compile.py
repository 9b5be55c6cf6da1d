"""What a first run pays for numba's compile: each compiled loop's seconds, with an empty cache.

Runs the README's ur5 move (``ptpopt.optimize``, the default law and
options) in a fresh process whose ``NUMBA_CACHE_DIR`` is an empty temporary
folder, so every compiled loop it reaches is compiled, as on a machine that
has just installed ptpopt. Then the same move again in that process (its
time without the compile), and a third process on the now filled cache (a
new process's start, numba's cache load included).

Prints, per run: the first move's time, the second's, the cached process's
first move, and each top-level compiled loop's compile time [s] (numba's
``numba:compile`` events; a loop's time includes the helpers compiled
inside it, which are listed indented under it when they take over
``--min`` seconds).

Run: ``python dev/bench/first_compile.py [--runs 2] [--min 0.5]``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[2]

MOVE = ([0.0, -1.57, 1.57, -1.57, -1.57, 0.0], [1.2, -1.05, 1.22, -1.75, -1.57, 0.52])
"""The README's ur5 move (its ``ptpopt optimize ur5`` line)."""

_CHILD = r"""
import json, sys, time
t0 = time.perf_counter()
from numba.core import event
stack, events = [], []

class Listener(event.Listener):
    def on_start(self, ev):
        stack.append(time.perf_counter())

    def on_end(self, ev):
        d = ev.data.get("dispatcher")
        name = getattr(getattr(d, "py_func", None), "__qualname__", str(d))
        events.append([len(stack) - 1, time.perf_counter() - stack.pop(), name])

event.register("numba:compile", Listener())
import numpy as np
import ptpopt
start, goal = json.loads(sys.argv[1])
robot = ptpopt.load_robot("ur5")
moves = []
for _ in range(2):
    t = time.perf_counter()
    res = ptpopt.optimize(robot, np.array(start), np.array(goal))
    moves.append(time.perf_counter() - t)
print(json.dumps({"moves": moves, "status": int(res.status), "energy": res.energy_opt,
                  "events": events, "process": time.perf_counter() - t0}))
"""


def child(cache: str) -> dict[str, Any]:
    """One fresh process on the cache folder ``cache``: its JSON report."""
    env = dict(os.environ, NUMBA_CACHE_DIR=cache)
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT), env.get("PYTHONPATH")]))
    out = subprocess.run(
        [sys.executable, "-c", _CHILD, json.dumps(MOVE)],
        env=env,
        capture_output=True,
        text=True,
        check=True,
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def tree(events: list[list[Any]], least: float) -> list[str]:
    """The compile events as indented lines, each loop above the helpers it compiled.

    numba reports a compile when it ends, so a helper compiled inside a loop
    comes before it, one level deeper; the lines are printed parent first.
    """
    lines: list[str] = []
    pending: list[list[str]] = [[]]
    for depth, seconds, name in events:
        while len(pending) <= depth + 1:
            pending.append([])
        line = "  " * (depth + 1) + f"{seconds:7.2f}  {name}"
        below = pending[depth + 1]
        pending[depth + 1] = []
        if depth == 0 or seconds >= least:
            pending[depth].append(line)
            pending[depth].extend(below)
        else:
            pending[depth].extend(below)
    lines.extend(pending[0])
    return lines


def main(argv: list[str] | None = None) -> int:
    """Parse the options, run the fresh and cached processes, print their figures."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=1, help="fresh caches, one after the other")
    ap.add_argument("--min", type=float, default=0.5, help="helpers shown from this many s")
    args = ap.parse_args(argv)
    for run in range(args.runs):
        with tempfile.TemporaryDirectory(prefix="ptpopt-numba-") as cache:
            cold = child(cache)
            warm = child(cache)
        top = [e for e in cold["events"] if e[0] == 0]
        print(
            f"run {run + 1}: first move {cold['moves'][0]:.2f} s, second {cold['moves'][1]:.2f} s;"
            f" a new process on the filled cache: first move {warm['moves'][0]:.2f} s;"
            f" {len(top)} compiled loops, {sum(e[1] for e in top):.2f} s compiling"
            f" (status {cold['status']}, energy {cold['energy']:.6f} J)"
        )
        for line in tree(cold["events"], args.min):
            print(line)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
