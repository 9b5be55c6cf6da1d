"""What bounds the double-trapezoid search's time (issues 11 and 27): its work, measured.

For each arm, on the seeded random moves of ``dev/bench/bench_arms.py`` (seed
11, each joint in 20-80 % of its range, default options), prints:

1. the cost of one inverse-dynamics sample (a column of
   ``Robot.rnea_columns``, Pinocchio's; and a row of the compiled
   ``Robot.torques`` that the search's candidates use): on a large batch
   with every core (the unit of
   the targets of issues 11 and 27, as ``bench_arms.py`` measures it), and
   at the batch sizes the search uses (one candidate, one 11-candidate
   gradient) on one thread and on every core (``rnea_columns`` runs the
   faster of the two, as it measures them: ``ptpopt._threads``; with
   OpenBLAS held to one thread in the search, two threads take about 0.6x
   the time on an idle 2-core machine); also with
   ``rotor_model="armature"`` (rotor inertia on the diagonal only), to show
   what the exact rotor bodies cost;
2. per move, median over the valid moves: wall time, energy evaluations
   (``Result.nfev``), inverse-dynamics samples computed, and the time those
   samples take at the search's batch sizes (a floor for any search that
   makes the same evaluations), next to the target's budget (150 000
   samples at the large-batch unit);
3. the same per phase of the search: the frictionless seed (with friction
   data the search first runs the same search without friction, whose
   optimum is one of its starts; its own phases are counted in it), the
   coarse grid, the box L-BFGS-B, the active-set SQP, block-Newton, the
   stencil check of the certificate, the clearance polish and validation
   (the search energies that rank the candidates and the exact checks of
   the best); with each phase's time inside the batched objective
   (``BatchObjective.energy_ah`` and the exact gradient's
   ``value_and_gradient_ah``) and its share: the rest is the optimiser's own
   Python and numpy (SciPy's loops, the constraints, the difference steps).

Wall times are the machine's of the moment (other processes share it);
evaluations and samples are deterministic.

Run: ``python dev/bench/cost_floor.py [--arms ur5,panda] [--moves 20]``.
"""

from __future__ import annotations

import argparse
import importlib
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import bench_arms  # noqa: E402

import ptpopt  # noqa: E402
from ptpopt._threads import team_size  # noqa: E402

TARGET_SAMPLES = 150_000
"""The median target of issues 11 and 27, in inverse-dynamics samples' worth of time."""

WHOLE = ("frictionless seed",)
"""Phases that hold their nested phases' work (the others count in the innermost only)."""

PHASES = (
    ("ptpopt.optimize.double_trapezoid.solver", "_frictionless_optimum", "frictionless seed"),
    ("ptpopt.optimize.double_trapezoid.search", "_coarse_search", "coarse grid"),
    ("ptpopt.optimize.double_trapezoid.search", "_joint_polish", "L-BFGS-B (box)"),
    ("ptpopt.optimize.double_trapezoid.active_set", "polish_active_set", "active-set SQP"),
    ("ptpopt.optimize.double_trapezoid.search", "_block_newton", "block-Newton"),
    ("ptpopt.optimize.double_trapezoid.search", "_stencil_improvement", "stencil check"),
    ("ptpopt.optimize.double_trapezoid.solver", "_clearance_constrained", "clearance polish"),
    ("ptpopt.optimize.double_trapezoid.solver", "_best_valid", "validation"),
)


def per_compiled_sample(robot: Any, n: int, threads: int, repeat: int = 50) -> float:
    """Seconds per row of the compiled RNEA (``Robot.torques``'s) on ``n`` rows, ``threads``."""
    from ptpopt._threads import split
    from ptpopt.model.adjoint import rnea_rows

    A = robot._adjoint
    rng = np.random.default_rng(0)
    q, v, a = (rng.uniform(-1, 1, (n, robot.n_joints)) for _ in range(3))
    out = np.empty((n, robot.n_joints))

    def fill(lo: int, hi: int) -> None:
        rnea_rows(A, q, v, a, out, lo, hi)

    split(n, threads, fill)
    best = float("inf")
    for _ in range(5):
        t0 = time.perf_counter()
        for _ in range(repeat):
            split(n, threads, fill)
        best = min(best, (time.perf_counter() - t0) / repeat)
    return best / n


def compiled(robot: Any) -> bool:
    """Whether ``Robot.torques`` runs the compiled RNEA on this robot (else Pinocchio's)."""
    from ptpopt import _jit

    return getattr(robot, "_adjoint", None) is not None and _jit.enabled(robot.n_joints)


def per_sample(robot: Any, n: int, threads: int, repeat: int = 50) -> float:
    """Seconds per column of Pinocchio's batched RNEA on ``n`` columns, ``threads`` threads."""
    import pinocchio as pin

    rng = np.random.default_rng(0)
    cols = [np.asfortranarray(rng.uniform(-1, 1, (robot.n_joints, n))) for _ in range(3)]
    out = np.empty((robot.n_joints, n), order="F")
    pool = pin.ModelPool(robot.model, threads)
    pin.rneaInParallel(threads, pool, *cols, out)
    best = float("inf")
    for _ in range(5):
        t0 = time.perf_counter()
        for _ in range(repeat):
            pin.rneaInParallel(threads, pool, *cols, out)
        best = min(best, (time.perf_counter() - t0) / repeat)
    return best / n


class Meter:
    """Wall time, evaluations and RNEA samples per phase of ``optimize()``.

    ``calls``: ``(samples, kind)`` of every RNEA call, ``kind`` ``"pinocchio"``
    or ``"compiled"`` (a compiled ``Robot.torques`` call; one that falls back
    to Pinocchio counts as its ``rnea_columns`` call). ``phase[label]``:
    ``[wall, samples, time inside the objective]``.
    """

    def __init__(self, robot: Any) -> None:
        self.samples = 0
        self.calls: list[tuple[int, str]] = []
        self.phase: dict[str, list[float]] = {}
        original, torques = robot.rnea_columns, getattr(robot, "torques", None)
        fast = compiled(robot)

        def counting(q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
            self.samples += q.shape[1]
            self.calls.append((q.shape[1], "pinocchio"))
            return original(q, v, a)

        def counting_rows(q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
            self.samples += q.shape[0]
            self.calls.append((q.shape[0], "compiled"))
            return torques(q, v, a)

        object.__setattr__(robot, "rnea_columns", counting)  # the robot is a frozen dataclass
        if torques is not None and fast:
            object.__setattr__(robot, "torques", counting_rows)
        self._active: list[str] = []
        self.objective = 0.0  # seconds inside the batched objective, in all
        for mod_name, fn_name, label in PHASES:
            self._wrap(importlib.import_module(mod_name), fn_name, label)
        search = importlib.import_module("ptpopt.optimize.double_trapezoid.search")
        for name in ("energy_ah", "value_and_gradient_ah"):
            self._time_objective(search.BatchObjective, name)

    def _time_objective(self, cls: Any, name: str) -> None:
        fn = getattr(cls, name)
        meter = self
        depth = [0]

        def timed(*args: Any, **kwargs: Any) -> Any:
            depth[0] += 1
            t0 = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                depth[0] -= 1
                if depth[0] == 0:
                    meter.objective += time.perf_counter() - t0

        setattr(cls, name, timed)

    def _wrap(self, mod: Any, name: str, label: str) -> None:
        fn = getattr(mod, name)
        meter = self

        def timed(*args: Any, **kwargs: Any) -> Any:
            if any(a in WHOLE for a in meter._active):
                return fn(*args, **kwargs)
            meter._active.append(label)  # nested phases count in the innermost only
            t0, s0, o0 = time.perf_counter(), meter.samples, meter.objective
            try:
                return fn(*args, **kwargs)
            finally:
                got = (time.perf_counter() - t0, meter.samples - s0, meter.objective - o0)
                meter._active.pop()
                rec = meter.phase.setdefault(label, [0.0, 0.0, 0.0])
                for i, x in enumerate(got):
                    rec[i] += x
                if meter._active:  # take it out of the enclosing phase (which holds its own)
                    p = meter.phase.setdefault(meter._active[-1], [0.0, 0.0, 0.0])
                    for i, x in enumerate(got):
                        p[i] -= x

        setattr(mod, name, timed)


def main(argv: list[str] | None = None) -> int:
    """Print the figures."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--arms", default="ur5,panda")
    ap.add_argument("--moves", type=int, default=20)
    ap.add_argument("--seed", type=int, default=11)
    args = ap.parse_args(argv)
    print(f"ptpopt {ptpopt.__version__}; seed {args.seed}, {args.moves} moves per arm")
    with tempfile.TemporaryDirectory() as tmp:
        for arm in args.arms.split(","):
            robot = bench_arms.robot_for(arm, Path(tmp))
            unit = bench_arms.id_sample_cost(robot)
            arm_name = arm if not arm.startswith("chain") else None
            armature = ptpopt.load_robot(arm_name, rotor_model="armature") if arm_name else None
            print(f"\n{arm} ({robot.n_joints} joints, {robot.model.njoints - 1} Pinocchio joints)")
            print(f"  one sample, large batch, all cores (the target's unit): {unit * 1e9:6.0f} ns")
            team = team_size()
            for n in (124, 1364):
                one = per_sample(robot, n, 1)
                line = f"  one sample, batch {n:5d}, 1 thread: {one * 1e9:5.0f} ns"
                if armature is not None:
                    line += f" (armature rotors {per_sample(armature, n, 1) * 1e9:5.0f} ns)"
                if team > 1:
                    line += f"; {team} threads: {per_sample(robot, n, team) * 1e9:5.0f} ns"
                if compiled(robot):
                    line += f"; compiled 1 thread {per_compiled_sample(robot, n, 1) * 1e9:5.0f} ns"
                    if team > 1:
                        line += f", {team}: {per_compiled_sample(robot, n, team) * 1e9:5.0f} ns"
                print(line)
            moves = bench_arms.random_moves(robot, args.moves, args.seed)
            ptpopt.optimize(robot, *moves[0])  # warm-up, before the meter
            meter = Meter(robot)
            walls, samples, floors, evals = [], [], [], []
            phases: dict[str, list[float]] = {}
            valid = 0
            for q0, q1 in moves:
                meter.samples, meter.calls, meter.phase = 0, [], {}
                t0 = time.perf_counter()
                res = ptpopt.optimize(robot, q0, q1)
                wall = time.perf_counter() - t0
                if res.status == 3:
                    continue
                valid += 1
                walls.append(wall)
                samples.append(meter.samples)
                evals.append(res.nfev)
                one = per_sample_cache(robot, meter.calls)
                floors.append(one)
                for _, _, label in PHASES:  # 0 where a phase did not run
                    t, s, o = meter.phase.get(label, (0.0, 0.0, 0.0))
                    phases.setdefault(label, []).append(t)
                    phases.setdefault(label + " samples", []).append(s)
                    phases.setdefault(label + " objective", []).append(o)
            med = statistics.median
            print(f"  valid moves: {valid} of {len(moves)}")
            if not valid:
                continue
            print(f"  median wall time per move:           {med(walls):7.3f} s")
            print(f"  median energy evaluations:           {med(evals):9,.0f}")
            print(f"  median inverse-dynamics samples:     {med(samples):9,.0f}")
            print(f"  their time at the search's batches:  {med(floors):7.3f} s  (a floor)")
            print(
                f"  the target: {TARGET_SAMPLES:,} samples x {unit * 1e9:.0f} ns = "
                f"{TARGET_SAMPLES * unit:.3f} s; samples needed / target: "
                f"{med(samples) / TARGET_SAMPLES:.1f}x"
            )
            print(
                "  per phase, mean over the valid moves (nested phases counted once), "
                "and the part inside the objective:"
            )
            for _, _, label in PHASES:
                t = float(np.mean(phases[label]))
                s = float(np.mean(phases[label + " samples"]))
                o = float(np.mean(phases[label + " objective"]))
                ran = sum(x > 0 for x in phases[label])
                share = f"{100 * o / t:3.0f} %" if t > 0 else "  - "
                print(
                    f"    {label:<18} {t * 1e3:8.1f} ms  {s:10,.0f} samples  "
                    f"{o * 1e3:8.1f} ms objective ({share})  (ran on {ran})"
                )
    return 0


_COST: dict[tuple[int, int, int, str], float] = {}


def per_sample_cache(robot: Any, calls: list[tuple[int, str]]) -> float:
    """Time of the RNEA calls ``calls`` (batch sizes, kinds) as the search runs them (a table)."""
    from ptpopt._threads import SMALL_BATCH

    total = 0.0
    for n, kind in calls:
        size = 1 << max(0, int(np.ceil(np.log2(max(n, 1)))))  # nearest power of two above
        team = team_size() if n >= SMALL_BATCH else 1
        key = (id(robot), size, team, kind)
        if key not in _COST:  # both run the faster of one thread and the team
            timing = per_compiled_sample if kind == "compiled" else per_sample
            _COST[key] = min(timing(robot, size, k, repeat=10) for k in {1, team})
        total += n * _COST[key]
    return total


if __name__ == "__main__":
    raise SystemExit(main())
