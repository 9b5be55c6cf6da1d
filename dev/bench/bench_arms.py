"""Real-arm benchmark: seeded random moves on ur5, panda and random chains.

For every arm, ``--moves`` random moves are drawn with a printed seed, each
joint's start and goal uniform in 20-80 % of its position range (joints
with an unbounded range use [-pi, pi]). Each move is optimised with default
options (collision check on). The script prints, per arm:

- the number of moves with a valid reference (status 3, a reference that
  already collides or violates a drive limit, is counted apart);
- the median, p90 and max wall time per move, also expressed in
  inverse-dynamics samples of the same robot: the cost of one column of
  ``Robot.rnea_columns`` on a large batch, measured in this run;
- the samples counted per move (median and p90): columns of ``rnea_columns``,
  plus the rows of ``Robot.rnea_vjp`` (the RNEA's exact vector-Jacobian
  product) and the compiled samples of ``Robot.torques`` (the search's
  forward RNEA), each weighted by its cost in RNEA samples, measured in this
  run;
- the status counts (0 optimised, 1 reference kept, 2 stopped early, 3 bad
  reference) and the median saving;
- with ``--json PATH``, every move's energies;
- beside them, the same moves as recorded with ptpopt 0.1.0
  (``dev/bench/records/arms_0.1.0.json``) and a move-by-move energy comparison.

With ``--law piecewise-linear`` (the richer law's thorough search) or
``--law piecewise-linear-fast`` (its fast search) the same moves run with
that law; 0.1.0's figures (the paper's law) are then not shown.

Run: ``python dev/bench/bench_arms.py [--moves 50] [--arms ur5,panda,chain6,chain7]
[--seed 11] [--law double-trapezoid] [--json out/arms.json]``. ``dev/bench/bench.py`` runs it
for ur5 and panda.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import statistics
import sys
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

import ptpopt
from ptpopt import load_robot, optimize

DEFAULT_ARMS = ("ur5", "panda", "chain6", "chain7")


def robot_for(name: str, tmp: Path) -> Any:
    """A bundled arm by name, or ``chainN``: a random N-joint chain (seed N)."""
    if name.startswith("chain"):
        from ptpopt.model.chains import random_chain_urdf

        n = int(name[5:])
        path = tmp / f"{name}.urdf"
        path.write_text(random_chain_urdf(n, seed=n))
        return load_robot(path, gravity=True)
    return load_robot(name)


def random_moves(robot: Any, n: int, seed: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """``n`` moves with every joint uniform in 20-80 % of its range."""
    rng = np.random.default_rng(seed)
    lo = np.where(np.isfinite(robot.lower), robot.lower, -math.pi)
    hi = np.where(np.isfinite(robot.upper), robot.upper, math.pi)
    a, b = lo + 0.2 * (hi - lo), lo + 0.8 * (hi - lo)
    return [(rng.uniform(a, b), rng.uniform(a, b)) for _ in range(n)]


def best_time(fn: Any, repeat: int) -> float:
    """The shortest of ``repeat`` timed calls of ``fn()``, after one untimed one."""
    fn()  # warm the pool, compile or load
    best = math.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def id_sample_cost(robot: Any, n: int = 20000, repeat: int = 5) -> float:
    """Seconds per column of ``robot.rnea_columns`` on a batch of ``n``."""
    rng = np.random.default_rng(0)
    cols = [np.asfortranarray(rng.uniform(-1, 1, (robot.n_joints, n))) for _ in range(3)]
    return best_time(lambda: robot.rnea_columns(*cols), repeat) / n


def vjp_sample_cost(robot: Any, n: int = 20000, repeat: int = 5) -> float:
    """Seconds per sample of ``robot.rnea_vjp`` on a batch of ``n`` (NaN where it is not there)."""
    if not getattr(robot, "has_rnea_vjp", False):  # another arm, or an older ptpopt
        return math.nan
    rng = np.random.default_rng(0)
    rows = [rng.uniform(-1, 1, (n, robot.n_joints)) for _ in range(4)]
    return best_time(lambda: robot.rnea_vjp(*rows), repeat) / n


def compiled_sample_cost(robot: Any, n: int = 20000, repeat: int = 5) -> float:
    """Seconds per row of ``robot.torques`` on a batch of ``n`` (NaN where it is not there)."""
    if not hasattr(robot, "torques"):  # an older ptpopt
        return math.nan
    rng = np.random.default_rng(0)
    rows = [rng.uniform(-1, 1, (n, robot.n_joints)) for _ in range(3)]
    return best_time(lambda: robot.torques(*rows), repeat) / n


LAWS = ("double-trapezoid", "double-trapezoid-exact", "piecewise-linear", "piecewise-linear-fast")
"""``--law``: the paper's (default), the paper's with ``gradient="exact"``, the richer law's
thorough search, its fast search."""


def law_keywords(
    law: str,
    polish_starts: int | None = None,
    grid: tuple[int, int] | None = None,
    sweeps: int | None = None,
) -> dict[str, Any]:
    """The keywords of :func:`ptpopt.optimize` for ``--law`` (and the paper's law's options:
    ``--polish-starts``, ``--grid``, ``--sweeps``; ``None``: the law's own)."""
    from ptpopt.optimize import DoubleTrapezoidOptions, PiecewiseLinearOptions

    given = {"polish_starts": polish_starts, "grid": grid, "sweeps": sweeps}
    opts = {k: v for k, v in given.items() if v is not None}
    planner = DoubleTrapezoidOptions(**opts)
    if law == "piecewise-linear-fast":  # its planner runs only where it hands over
        fast = PiecewiseLinearOptions(search="fast", planner=planner)
        return {"law": "piecewise-linear", "law_options": fast}
    if law == "double-trapezoid-exact":
        planner = DoubleTrapezoidOptions(gradient="exact", **opts)
    if not opts and law != "double-trapezoid-exact":
        return {"law": law}  # each law's own defaults
    if law == "piecewise-linear":
        return {"law": law, "law_options": PiecewiseLinearOptions(planner=planner)}
    return {"law": "double-trapezoid", "law_options": planner}


def bench_arm(
    name: str,
    moves: int,
    seed: int,
    tmp: Path,
    law: str = "double-trapezoid",
    polish_starts: int | None = None,
    grid: tuple[int, int] | None = None,
    sweeps: int | None = None,
) -> dict[str, Any]:
    """Optimise ``moves`` random moves of one arm; per-move records and summary."""
    robot = robot_for(name, tmp)
    per_sample = id_sample_cost(robot)
    vjp_ratio = vjp_sample_cost(robot) / per_sample  # a VJP sample in RNEA samples' time
    fwd_ratio = compiled_sample_cost(robot) / per_sample  # a compiled sample, the same
    records = []
    kw = law_keywords(law, polish_starts, grid, sweeps)
    if law not in LAWS[:2]:
        optimize(robot, *random_moves(robot, 1, seed)[0], **kw)  # warm-up: imports, CasADi
    for k, (q0, q1) in enumerate(random_moves(robot, moves, seed)):
        with counted_samples(robot) as counted:
            t0 = time.perf_counter()
            res = optimize(robot, q0, q1, **kw)
            wall = time.perf_counter() - t0
        records.append(
            {
                "index": k,
                "q_start": q0.tolist(),
                "q_goal": q1.tolist(),
                "status": int(res.status),
                "success": bool(res.success),
                "energy_ref": float(res.energy_ref),
                "energy_opt": float(res.energy_opt),
                "saving_percent": float(res.saving_percent),
                "wall": wall,
                "nfev": int(res.nfev),
                # RNEA samples, plus the VJPs and compiled samples at their measured cost
                "id_samples": round(
                    counted[0]
                    + (counted[1] * vjp_ratio if counted[1] else 0)
                    + (counted[2] * fwd_ratio if counted[2] else 0)
                ),
                "rnea_samples": counted[0],
                "vjp_samples": counted[1],
                "compiled_samples": counted[2],
                "message": res.message,
            }
        )
        print(
            f"  {name} move {k:3d}: status {res.status}, {wall * 1e3:7.0f} ms, "
            f"nfev {res.nfev:5d}, ID samples {counted[0]:8d} + VJP {counted[1]:8d} "
            f"+ compiled {counted[2]:8d}, "
            f"saving {res.saving_percent:6.2f} %",
            file=sys.stderr,
            flush=True,
        )
    return {
        "arm": name,
        "n_joints": robot.n_joints,
        "per_sample": per_sample,
        "vjp_per_rnea_sample": vjp_ratio,
        "compiled_per_rnea_sample": fwd_ratio,
        "moves": records,
    }


@contextmanager
def counted_samples(robot: Any) -> Iterator[list[int]]:
    """Count the inverse-dynamics samples computed in the block.

    ``[rnea_columns columns, rnea_vjp rows, compiled rows]``: the RNEA's, its
    vector-Jacobian product's and the compiled forward RNEA's samples (those
    of ``Robot.torques`` where it is compiled; elsewhere it calls ``rnea_columns``).
    """
    counted = [0, 0, 0]
    cls = type(robot)
    rnea, vjp = cls.rnea_columns, getattr(cls, "rnea_vjp", None)
    torques = getattr(cls, "torques", None)
    from ptpopt import _jit

    # Robot.torques is compiled where the adjoint applies; elsewhere it calls rnea_columns
    fast = getattr(robot, "_adjoint", None) is not None and _jit.enabled(robot.n_joints)

    def counting_rows(self: Any, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        counted[2] += q.shape[0]  # on the caller's thread, before any split
        return torques(self, q, v, a)

    def counting(self: Any, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        counted[0] += q.shape[1]
        return rnea(self, q, v, a)

    def counting_vjp(self: Any, q: np.ndarray, *rest: np.ndarray) -> Any:
        counted[1] += q.shape[0]
        return vjp(self, q, *rest)

    cls.rnea_columns = counting  # type: ignore[method-assign]
    if vjp is not None:
        cls.rnea_vjp = counting_vjp  # type: ignore[method-assign]
    if torques is not None and fast:
        cls.torques = counting_rows  # type: ignore[method-assign]
    try:
        yield counted
    finally:
        cls.rnea_columns = rnea  # type: ignore[method-assign]
        if vjp is not None:
            cls.rnea_vjp = vjp  # type: ignore[method-assign]
        if torques is not None and fast:
            cls.torques = torques  # type: ignore[method-assign]


def _median_p90(values: list[float]) -> tuple[float, float]:
    if not values:
        return math.nan, math.nan
    return statistics.median(values), float(np.percentile(values, 90))


def summarise(arm: dict[str, Any]) -> dict[str, Any]:
    """Median / p90 / max over the moves with a valid reference."""
    valid = [m for m in arm["moves"] if m["status"] != 3]
    walls = sorted(m["wall"] for m in valid) or [math.nan]
    counts = {s: sum(m["status"] == s for m in arm["moves"]) for s in range(4)}
    savings = [m["saving_percent"] for m in valid] or [math.nan]
    p90 = float(np.percentile(walls, 90))
    return {
        "valid": len(valid),
        "median": statistics.median(walls),
        "p90": p90,
        "max": max(walls),
        "median_samples": statistics.median(walls) / arm["per_sample"],
        "p90_samples": p90 / arm["per_sample"],
        "counts": counts,
        "median_saving": statistics.median(savings),
        # deterministic work per move (older records have no sample counts)
        "nfev": _median_p90([m["nfev"] for m in valid]),
        "id_samples": _median_p90([m["id_samples"] for m in valid if "id_samples" in m]),
    }


def compare(now: dict[str, Any], old_path: Path) -> list[str]:
    """Move-by-move energy comparison with an earlier ``--json`` output."""
    old = {a["arm"]: a for a in json.loads(old_path.read_text())["arms"]}
    lines = []
    for arm in now["arms"]:
        prev = old.get(arm["arm"])
        if prev is None:
            continue
        same = [
            (m, p)
            for m, p in zip(arm["moves"], prev["moves"])
            if m["q_start"] == p["q_start"] and m["status"] != 3 and p["status"] != 3
        ]
        # a reference energy farther than the energies' accuracy (1e-6 of E_ref each): another
        # model or drive data (e.g. friction since 0.1.0), so the optima are not comparable
        pairs = [(m, p) for m, p in same if abs(m["energy_ref"] / p["energy_ref"] - 1) <= 1e-5]
        if len(pairs) < len(same):
            lines.append(
                f"{arm['arm']:8s} vs {old_path.name}: {len(same) - len(pairs)} of {len(same)} "
                "moves not compared: their E_ref differs (another energy model or drive data)"
            )
        if not pairs:
            continue
        worse = [(m, p) for m, p in pairs if m["energy_opt"] > p["energy_opt"] * (1 + 1e-9)]
        better = [(m, p) for m, p in pairs if m["energy_opt"] < p["energy_opt"] * (1 - 1e-9)]
        rel = [(m["energy_opt"] - p["energy_opt"]) / p["energy_ref"] for m, p in pairs]
        worst = max(rel) if rel else math.nan
        lines.append(
            f"{arm['arm']:8s} vs {old_path.name}: {len(pairs)} moves compared, "
            f"{len(better)} lower E_opt, {len(worse)} higher (worst {worst * 100:+.4f} % of "
            f"E_ref), "
            f"median change {statistics.median(rel) * 100 if rel else math.nan:+.4f} % of E_ref"
        )
        for m, p in worse[:5]:
            lines.append(f"    move {m['index']}: {p['energy_opt']:.6f} -> {m['energy_opt']:.6f} J")
    return lines


BEFORE = Path(__file__).resolve().parent / "records" / "arms_0.1.0.json"
"""The same benchmark recorded with ptpopt 0.1.0 (seed 11, 50 moves per arm)."""


def table(arms: list[dict[str, Any]]) -> list[str]:
    """The summary table of :func:`bench_arm` outputs, one row per arm."""
    head = (
        f"{'arm':8s} {'n':>2s} {'valid':>5s} {'median':>8s} {'p90':>8s} {'max':>8s} "
        f"{'med [ID smp]':>12s} {'p90 [ID smp]':>12s} {'ID smp':>7s} "
        f"{'st0':>4s} {'st1':>4s} {'st2':>4s} {'st3':>4s} {'saving':>7s} "
        f"{'evals med/p90':>13s} {'counted ID smp med/p90':>22s}"
    )
    lines = [head, "-" * len(head)]
    for arm in arms:
        s = summarise(arm)
        arm["summary"] = s
        c = s["counts"]
        lines.append(
            f"{arm['arm']:8s} {arm['n_joints']:2d} {s['valid']:5d} {s['median']:7.3f}s "
            f"{s['p90']:7.3f}s {s['max']:7.3f}s {s['median_samples']:12,.0f} "
            f"{s['p90_samples']:12,.0f} {arm['per_sample'] * 1e9:5.0f}ns "
            f"{c[0]:4d} {c[1]:4d} {c[2]:4d} {c[3]:4d} {s['median_saving']:6.2f}% "
            f"{s['nfev'][0]:6.0f}/{s['nfev'][1]:<6.0f} "
            f"{s['id_samples'][0]:10,.0f}/{s['id_samples'][1]:<11,.0f}"
        )
    return lines


def real_arm_section(moves: int, seed: int, arms: tuple[str, ...]) -> list[str]:
    """Run the benchmark; its table, 0.1.0's on the same moves, and the comparison."""
    out: dict[str, Any] = {"seed": seed, "moves": moves, "arms": []}
    with tempfile.TemporaryDirectory() as tmp:
        for name in arms:
            out["arms"].append(bench_arm(name, moves, seed, Path(tmp)))
    lines = [f"seed {seed}, {moves} moves per arm, each joint uniform in 20-80 % of its range"]
    lines += table(out["arms"])
    lines += before_lines(out, arms, moves, seed)
    return lines


def before_lines(out: dict[str, Any], arms: tuple[str, ...], moves: int, seed: int) -> list[str]:
    """0.1.0's figures on the same moves (recorded) and the move-by-move comparison."""
    if not BEFORE.exists() or seed != json.loads(BEFORE.read_text())["seed"]:
        return []
    old = json.loads(BEFORE.read_text())
    old_arms = [{**a, "moves": a["moves"][:moves]} for a in old["arms"] if a["arm"] in arms]
    lines = ["the same moves with ptpopt 0.1.0 (recorded in dev/bench/records/arms_0.1.0.json):"]
    lines += table(old_arms)[2:]
    return lines + compare(out, BEFORE)


def _grid(text: str) -> tuple[int, int]:
    """``--grid A,U`` as ``(A, U)``."""
    try:
        a, u = (int(x) for x in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--grid takes A,U (two integers), got {text!r}") from None
    return a, u


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print its table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--moves", type=int, default=50)
    ap.add_argument("--arms", default=",".join(DEFAULT_ARMS))
    ap.add_argument("--seed", type=int, default=11)
    ap.add_argument("--json", type=Path)
    ap.add_argument("--law", default="double-trapezoid", choices=LAWS)
    ap.add_argument("--compare", type=Path, help="an earlier --json output: move-by-move energies")
    ap.add_argument(
        "--polish-starts",
        type=int,
        help="the paper's law's polish_starts (DoubleTrapezoidOptions; default: its own)",
    )
    ap.add_argument(
        "--grid",
        type=_grid,
        help="the paper's law's coarse grid, points in alpha and u as A,U (default: its own)",
    )
    ap.add_argument("--sweeps", type=int, help="the paper's law's sweeps (default: its own)")
    args = ap.parse_args(argv)
    load = os.getloadavg()
    print(
        f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
        f"load average at start {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}"
    )
    print(
        f"ptpopt {ptpopt.__version__}, Python {platform.python_version()}; seed {args.seed}; "
        f"law {args.law}"
        + "".join(
            f", {name} {value}"
            for name, value in (
                ("polish_starts", args.polish_starts), ("grid", args.grid), ("sweeps", args.sweeps)
            )
            if value is not None
        )
    )  # fmt: skip
    arms = tuple(args.arms.split(","))
    out: dict[str, Any] = {"seed": args.seed, "moves": args.moves, "arms": []}
    with tempfile.TemporaryDirectory() as tmp:
        for name in arms:
            out["arms"].append(
                bench_arm(
                    name,
                    args.moves,
                    args.seed,
                    Path(tmp),
                    args.law,
                    args.polish_starts,
                    args.grid,
                    args.sweeps,
                )  # fmt: skip
            )
    before = before_lines(out, arms, args.moves, args.seed) if args.law in LAWS[:2] else []
    for line in table(out["arms"]) + before + (compare(out, args.compare) if args.compare else []):
        print(line)
    if args.json:
        tmp_path = args.json.with_suffix(args.json.suffix + ".tmp")
        tmp_path.write_text(json.dumps(out, indent=1))
        tmp_path.replace(args.json)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
