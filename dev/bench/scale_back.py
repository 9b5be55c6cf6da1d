"""The scale-back bisection on the moves whose optimum fails a check (the clearance, mostly).

A candidate that fails an exact check is scaled back by bisection
(:meth:`ptpopt.problem.constraints.CandidateValidator.validate`). After the
first candidate, a scale-back only has to beat the motion the search already
holds, and stops once it cannot (``beat``; :data:`SCALE_SLOPE`). This
script counts, over seeded ur5 moves with default options:

- the scale-backs, their trials (each an exact check: limits, collision
  bound, energy), and how many stopped early;
- with ``--audit``, each early stop's bisection run on to its end beside the
  real one: how many would then have beaten the motion held (the early stop
  would have changed the result; must be 0), and, over every scale-back (the
  early stops run to their end), the steepest fall of the energy between
  consecutive passing scales, in units of the reference's ``sum_j ∫|P_j|``
  per unit of scale (the bound assumed is :data:`SCALE_SLOPE`). The audit's
  extra checks move coal's warm start for the queries after them, so an
  audited run is not bit for bit the plain one.

Moves: ``--program N`` moves of the program benchmark's seeded ur5 program
(seed 12, ``dev/bench/bench_program.py``) and ``--moves M`` of
``bench_arms.py``'s seeded moves (seed 11). One thread, as a program's
worker runs.

Run: ``python dev/bench/scale_back.py [--program 60] [--moves 40] [--audit]``.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

import ptpopt
from ptpopt import _threads
from ptpopt.problem import constraints

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import bench_arms  # noqa: E402
from bench_program import seeded_program  # noqa: E402


def moves(robot: ptpopt.Robot, program: int, random_moves: int) -> list[tuple[str, Any, Any]]:
    """The program's consecutive waypoints, then bench_arms' random moves."""
    out = []
    if program:
        w = seeded_program(robot, program + 1, 12)
        out += [(f"program {i}", w[i], w[i + 1]) for i in range(program)]
    if random_moves:
        for i, (a, b) in enumerate(bench_arms.random_moves(robot, random_moves, 11)):
            out.append((f"random {i}", a, b))
    return out


class Counter:
    """Wraps ``CandidateValidator.validate`` and ``passes`` and counts what they did."""

    def __init__(self, audit: bool) -> None:
        self.audit = audit
        self.validates = self.bisections = self.trials = self.early = 0
        self.would_win = 0
        self.early_trials = 0  # trials the early stops took
        self.full_trials = 0  # trials the early stops' bisections took when run to the end
        self.slope = 0.0  # steepest fall between passing scales, per unit of scale
        self.scale = 0.0  # [J] the current move's reference sum_j ∫|P_j|
        self._validate = constraints.CandidateValidator.validate
        self._passes = constraints.CandidateValidator.passes
        self._log: list[tuple[float, float | None]] | None = None

    def install(self) -> None:
        counter = self

        def passes(self: Any, traj: Any) -> Any:
            out = counter._passes(self, traj)
            if counter._log is not None:
                counter._log[-1] = (counter._log[-1][0], None if out is None else out[0].total)
            return out

        def validate(
            self: Any, cand: Any, scaled: Any, beat: float | None = None, slope: float = 0.0
        ) -> Any:
            counter.validates += 1
            log: list[tuple[float, float | None]] = []

            def traced(s: float) -> Any:
                log.append((s, None))
                return scaled(s)

            counter._log = log
            found = counter._validate(self, cand, traced, beat, slope)
            counter._log = None
            if not log:
                return found
            counter.bisections += 1
            counter.trials += len(log)
            stopped = len(log) < constraints.BISECTION_STEPS
            counter.early += stopped
            counter.early_trials += len(log) if stopped else 0
            if slope > 0:  # the move's energy scale: the reference's sum_j ∫|P_j| [J]
                counter.scale = slope / constraints.SCALE_SLOPE
            trials = log
            if counter.audit and stopped:
                full: list[tuple[float, float | None]] = []

                def traced_full(s: float) -> Any:
                    full.append((s, None))
                    return scaled(s)

                counter._log = full
                whole = counter._validate(self, cand, traced_full)
                counter._log = None
                counter.full_trials += len(full)
                won = whole.breakdown is not None and whole.breakdown.total < beat
                counter.would_win += won
                trials = full
            ok = sorted((s, e) for s, e in trials if e is not None)
            for (s0, e0), (s1, e1) in zip(ok, ok[1:], strict=False):
                if s1 > s0 and counter.scale > 0:
                    counter.slope = max(counter.slope, abs(e1 - e0) / (s1 - s0) / counter.scale)
            return found

        constraints.CandidateValidator.validate = validate  # type: ignore[method-assign]
        constraints.CandidateValidator.passes = passes  # type: ignore[method-assign]


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--program", type=int, default=60, help="program moves (seed 12)")
    p.add_argument("--moves", type=int, default=40, help="bench_arms random moves (seed 11)")
    p.add_argument("--audit", action="store_true", help="run each early stop to its end too")
    args = p.parse_args(argv)
    robot = ptpopt.load_robot("ur5")
    todo = moves(robot, args.program, args.moves)
    counter = Counter(args.audit)
    counter.install()
    t0 = time.perf_counter()
    with _threads.team_override(1):
        for name, a, b in todo:
            before = counter.trials
            res = ptpopt.optimize(robot, a, b)
            if counter.trials > before:
                print(
                    f"{name:12s} status {int(res.status)}  E_opt {res.energy_opt:.9f} J  "
                    f"trials {counter.trials - before}",
                    flush=True,
                )
    wall = time.perf_counter() - t0
    print(
        f"{len(todo)} moves in {wall:.1f} s: {counter.validates} validations, "
        f"{counter.bisections} scale-backs, {counter.trials} trials, "
        f"{counter.early} stopped early after {counter.early_trials} trials in all "
        f"(SCALE_SLOPE {constraints.SCALE_SLOPE:g})"
    )
    if args.audit:
        print(
            f"audit: the early stops run to the end took {counter.full_trials} trials "
            f"({counter.full_trials - counter.early_trials} more); "
            f"{counter.would_win} of {counter.early} would have won; over every scale-back "
            f"the steepest fall of the energy between passing scales was {counter.slope:.3f} "
            "times the reference's sum_j ∫|P_j| per unit of scale"
        )
    return 1 if counter.would_win else 0


if __name__ == "__main__":
    raise SystemExit(main())
