"""A compiled path of the search against the general one, move by move, alternated in one process.

Two such paths, chosen by ``--path``:

- ``value`` (the default): ``BatchObjective.energy_ah`` takes its values
  from :func:`ptpopt.energy.fused.drawn_energies` where
  :func:`~ptpopt.energy.fused.drawn_applies`, and otherwise from
  ``evaluate_ah`` and ``_value`` (the per-piece arrays, the sums,
  ``_assemble`` and the penalty in numpy);
- ``bounds``: ``BatchObjective.parameters_and_bounds`` takes ``alpha``,
  ``h1`` and the bounds of ``h1`` from
  :meth:`ptpopt.problem.reference.PTPProblem.box_parameters` (one compiled
  call) where it applies, and otherwise from ``h1_bounds`` and numpy;
- ``held``: :func:`ptpopt.optimize` holds the compiled loops' setting and
  the team's size for the call (:func:`ptpopt._jit.held`), or every question
  reads the environment again.

Both ways give the same numbers to the bit, so the same search. This
script optimises the seeded random moves of
``dev/bench/bench_arms.py`` (seed 11) with default options both ways, in
alternating rounds (``general, compiled``, then ``compiled, general``, ...)
in one process, checks that every move's energy, evaluation count and
status are the same both ways, and prints each round's wall time and the
ratio of the medians. Alternating in one process keeps the machine's drift
out of the ratio (this project's VM moves by 10-20 % between runs).

Run: ``python dev/bench/value_path.py [--path value|bounds|held] [--arm ur5] [--moves 12]
[--rounds 6]``.
"""

from __future__ import annotations

import argparse
import contextlib
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import bench_arms  # noqa: E402

import ptpopt  # noqa: E402
from ptpopt import _jit  # noqa: E402
from ptpopt.energy import PAPER_MODEL, DriveArrays, fused  # noqa: E402
from ptpopt.optimize.double_trapezoid import search  # noqa: E402
from ptpopt.problem.reference import PTPProblem  # noqa: E402


class Switch:
    """One compiled path: turned on and off, and its calls counted by the way it was set."""

    def __init__(self, path: str) -> None:
        self.path, self.on = path, True
        self.calls = {True: 0, False: 0}
        if path == "value":
            self.real, self.value = fused.drawn_applies, fused.drawn_energies
            fused.drawn_applies = lambda *a: self.on and self.real(*a)  # type: ignore[assignment]
            fused.drawn_energies = self._counted(self.value)  # type: ignore[assignment]
        elif path == "held":
            self.value = _jit.held
            _jit.held = self._held  # type: ignore[assignment]
        else:
            self.value = PTPProblem.box_parameters
            PTPProblem.box_parameters = self._counted(self.value)  # type: ignore[method-assign]
            self.timed = search.BatchObjective.parameters_and_bounds
            search.BatchObjective.parameters_and_bounds = self._timed(self.timed)  # type: ignore[method-assign]
        self.inside = {True: 0.0, False: 0.0}  # [s] in the switched function, by the setting

    def _held(self):  # type: ignore[no-untyped-def]
        if not self.on:
            return contextlib.nullcontext()
        self.calls[True] += 1
        return self.value()

    def _timed(self, fn):  # type: ignore[no-untyped-def]
        def timed(*a, **k):  # type: ignore[no-untyped-def]
            t0 = time.perf_counter()
            try:
                return fn(*a, **k)
            finally:
                self.inside[self.on] += time.perf_counter() - t0

        return timed

    def _counted(self, fn):  # type: ignore[no-untyped-def]
        def counted(*a, **k):  # type: ignore[no-untyped-def]
            out = fn(*a, **k)
            self.calls[self.on] += out is not None
            return out

        return counted

    def set(self, on: bool) -> None:
        self.on = on
        if self.path == "bounds":
            search.BOX_COMPILED = on

    def applies(self, robot) -> bool:  # type: ignore[no-untyped-def]
        if self.path == "value":
            return bool(self.real(DriveArrays.of(robot), PAPER_MODEL, robot.n_joints))
        if self.path == "held":
            return True
        return _jit.enabled(robot.n_joints) and robot.acceleration_limit is None

    def restore(self) -> None:
        if self.path == "value":
            fused.drawn_applies, fused.drawn_energies = self.real, self.value
        elif self.path == "held":
            _jit.held = self.value  # type: ignore[assignment]
        else:
            PTPProblem.box_parameters = self.value  # type: ignore[method-assign]
            search.BatchObjective.parameters_and_bounds = self.timed  # type: ignore[method-assign]
        search.BOX_COMPILED = True


def main(argv: list[str] | None = None) -> int:
    """Run both ways, check the results, print the times."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--path", choices=("value", "bounds", "held"), default="value")
    ap.add_argument("--arm", default="ur5", help="ur5, panda, ... or chainN")
    ap.add_argument("--moves", type=int, default=12)
    ap.add_argument("--rounds", type=int, default=6, help="rounds per path")
    args = ap.parse_args(argv)
    switch = Switch(args.path)
    times: dict[bool, list[float]] = {True: [], False: []}
    seen: dict[bool, list[tuple[float, int, int]]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        robot = bench_arms.robot_for(args.arm, Path(tmp))
        if not switch.applies(robot):
            print(f"{args.arm}: the {args.path} path does not apply (drives, joints or numba)")
            return 1
        moves = bench_arms.random_moves(robot, args.moves, 11)
        ptpopt.optimize(robot, *moves[0])  # warm-up: compiles, pools, caches
        switch.inside = {True: 0.0, False: 0.0}
        for r in range(args.rounds):
            for on in (True, False) if r % 2 else (False, True):
                switch.set(on)
                t0 = time.perf_counter()
                res = [ptpopt.optimize(robot, q0, q1) for q0, q1 in moves]
                times[on].append(time.perf_counter() - t0)
                got = [(x.energy_opt, x.nfev, int(x.status)) for x in res]
                if seen.setdefault(on, got) != got:
                    print(f"round {r}: the {'compiled' if on else 'general'} path changed a move")
                    return 1
    switch.restore()
    calls = switch.calls
    same = seen[True] == seen[False]
    print(f"{args.arm}: the {args.path} path, {args.moves} moves, {args.rounds} rounds, seed 11")
    on_name, off_name = ("held", "re-read") if args.path == "held" else ("compiled", "general")
    for on in (False, True):
        row = " ".join(f"{t:6.2f}" for t in times[on])
        print(f"  {on_name if on else off_name:8s} [s]: {row}")
    ratio = statistics.median(times[True]) / statistics.median(times[False])
    pairs = [a / b for a, b in zip(times[True], times[False], strict=True)]
    spread = f"{min(pairs):.3f}-{max(pairs):.3f}"
    print(f"  {on_name} / {off_name}: median ratio {ratio:.3f}, per round {spread}")
    print(f"  {on_name} calls per round: {calls[True] // args.rounds}, {off_name}: {calls[False]}")
    if args.path == "bounds":
        inside = {on: switch.inside[on] / args.rounds for on in (False, True)}
        print(
            f"  in parameters_and_bounds per round [s]: general {inside[False]:.3f}, "
            f"compiled {inside[True]:.3f}"
        )
    print(f"  the same energies, evaluations and statuses both ways: {same}")
    return 0 if same and calls[True] > 0 and calls[False] == 0 else 1


if __name__ == "__main__":
    raise SystemExit(main())
