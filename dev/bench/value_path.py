"""The search's compiled value against the general path, move by move, alternated in one process.

``BatchObjective.energy_ah`` takes its values from
:func:`ptpopt.energy.fused.drawn_energies` where
:func:`~ptpopt.energy.fused.drawn_applies`, and otherwise from
``evaluate_ah`` and ``_value`` (the per-piece arrays, the sums, ``_assemble``
and the penalty in numpy). Both give the same numbers to the bit, so the
same search. This script optimises the seeded random moves of
``dev/bench/bench_arms.py`` (seed 11) with default options both ways, in
alternating rounds (``general, compiled``, then ``compiled, general``, ...)
in one process, checks that every move's energy, evaluation count and
status are the same both ways, and prints each round's wall time and the
ratio of the medians. Alternating in one process keeps the machine's drift
out of the ratio (this project's VM moves by 10-20 % between runs).

Run: ``python dev/bench/value_path.py [--arm ur5] [--moves 12] [--rounds 6]``.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import bench_arms  # noqa: E402

import ptpopt  # noqa: E402
from ptpopt.energy import PAPER_MODEL, DriveArrays, fused  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    """Run both ways, check the results, print the times."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--arm", default="ur5", help="ur5, panda, ... or chainN")
    ap.add_argument("--moves", type=int, default=12)
    ap.add_argument("--rounds", type=int, default=6, help="rounds per path")
    args = ap.parse_args(argv)
    real = fused.drawn_applies
    compiled = {"on": True}
    fused.drawn_applies = lambda *a: compiled["on"] and real(*a)  # type: ignore[assignment]
    value = fused.drawn_energies
    calls = {True: 0, False: 0}

    def counted(*a, **k):  # type: ignore[no-untyped-def]
        calls[compiled["on"]] += 1
        return value(*a, **k)

    fused.drawn_energies = counted  # type: ignore[assignment]
    times: dict[bool, list[float]] = {True: [], False: []}
    seen: dict[bool, list[tuple[float, int, int]]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        robot = bench_arms.robot_for(args.arm, Path(tmp))
        if not real(DriveArrays.of(robot), PAPER_MODEL, robot.n_joints):
            print(f"{args.arm}: the compiled value does not apply (drives, joints or numba)")
            return 1
        moves = bench_arms.random_moves(robot, args.moves, 11)
        ptpopt.optimize(robot, *moves[0])  # warm-up: compiles, pools, caches
        for r in range(args.rounds):
            for on in (True, False) if r % 2 else (False, True):
                compiled["on"] = on
                t0 = time.perf_counter()
                res = [ptpopt.optimize(robot, q0, q1) for q0, q1 in moves]
                times[on].append(time.perf_counter() - t0)
                got = [(x.energy_opt, x.nfev, int(x.status)) for x in res]
                if seen.setdefault(on, got) != got:
                    print(f"round {r}: the {'compiled' if on else 'general'} path changed a move")
                    return 1
    fused.drawn_applies, fused.drawn_energies = real, value  # type: ignore[assignment]
    same = seen[True] == seen[False]
    print(f"{args.arm}: {args.moves} moves, {args.rounds} rounds per path, seed 11")
    for on in (False, True):
        row = " ".join(f"{t:6.2f}" for t in times[on])
        print(f"  {'compiled' if on else 'general ':8s} [s]: {row}")
    ratio = statistics.median(times[True]) / statistics.median(times[False])
    pairs = [a / b for a, b in zip(times[True], times[False], strict=True)]
    spread = f"{min(pairs):.3f}-{max(pairs):.3f}"
    print(f"  compiled / general: median ratio {ratio:.3f}, per round {spread}")
    print(f"  compiled values per round: {calls[True] // args.rounds}, general: {calls[False]}")
    print(f"  the same energies, evaluations and statuses both ways: {same}")
    return 0 if same and calls[True] > 0 and calls[False] == 0 else 1


if __name__ == "__main__":
    raise SystemExit(main())
