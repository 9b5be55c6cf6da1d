#!/usr/bin/env python3
"""Energy quality on real arms (issue 15): how much of the available saving each law captures.

For ``--moves`` seeded random moves per arm (the moves of
``dev/bench/bench_arms.py``: seed 11, each joint in 20-80 % of its range) this
runs the paper's law (``law="double-trapezoid"``), the piecewise-linear law
(``law="piecewise-linear"``), optionally the same with the bottleneck
reshaped (``--reshaped``), optionally the same law's fast search
(``--fast``: ``PiecewiseLinearOptions(search="fast")``, with ``--reshaped``
also reshaped), and optionally the optimal-control bounds
(``--bound a``, ``--bound b``; need casadi, tens of seconds each), and prints
per move the energies [J], wall times [s], statuses and each law's share of
the saving that bound (a) says is available, ``(E_ref - E_law) / (E_ref -
E_bound_a)``; then medians per arm. Moves whose reference is invalid
(status 3: a drive limit or a collision) are listed and left out of the
medians. ``--json PATH`` writes every record.

With ``--warm-start`` the bounds start IPOPT at the piecewise-linear law's
optimum instead of the reference (``energy_bound(..., start=result)``).

A bound marked ``c`` had the clearance as a constraint (its unconstrained motion
came too close), ``!`` one whose motion does not keep it.

Run: ``python dev/quality/quality.py [--arms ur5,panda] [--moves 10] [--bound a,b] [--reshaped]
[--fast] [--warm-start]``.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))

import bench_arms  # noqa: E402

import ptpopt  # noqa: E402
from ptpopt.optimize import PiecewiseLinearOptions  # noqa: E402


def timed(fn: Any, *args: Any, **kw: Any) -> tuple[Any, float]:
    """``fn(*args, **kw)`` and its wall time in [s]."""
    t0 = time.perf_counter()
    out = fn(*args, **kw)
    return out, time.perf_counter() - t0


def one_move(
    robot: Any, q0: Any, q1: Any, laws: list[str], bounds: list[str], warm: bool = False
) -> dict[str, Any]:
    """Energies, times and statuses of every law (and bound) on one move.

    With ``warm`` the bounds start IPOPT at the piecewise-linear law's optimum.
    """
    rec: dict[str, Any] = {}
    start = None
    for law in laws:
        kw: dict[str, Any] = {"law": "piecewise-linear" if law != "double-trapezoid" else law}
        if law.startswith("fast"):
            kw["law_options"] = PiecewiseLinearOptions(
                search="fast", reshape_bottleneck=law == "fast-reshaped"
            )
        elif law == "reshaped":
            kw["law_options"] = PiecewiseLinearOptions(reshape_bottleneck=True)
        res, dt = timed(ptpopt.optimize, robot, q0, q1, **kw)
        rec["e_ref"] = res.energy_ref
        rec["status_ref_invalid"] = res.status == 3
        rec[law] = {"energy": res.energy_opt, "time": dt, "status": int(res.status)}
        if law == "piecewise-linear" and warm:
            start = res
    if rec.get("status_ref_invalid"):
        return rec
    for variant in bounds:
        from ptpopt.bound import energy_bound

        b, dt = timed(energy_bound, robot, q0, q1, variant=variant, start=start)
        rec[f"bound_{variant}"] = {
            "energy": b.energy,
            "time": dt,
            "success": bool(b.success),
            "status": b.status,
            "clearance_points": int(b.clearance_points),
            "clearance_issue": b.clearance_issue,
        }
    return rec


def share(rec: dict[str, Any], law: str, bound: str = "bound_a") -> float | None:
    """The law's share of the bound's saving (``None`` without that bound)."""
    b = rec.get(bound)
    if b is None or law not in rec or rec["e_ref"] <= b["energy"]:
        return None
    return (rec["e_ref"] - rec[law]["energy"]) / (rec["e_ref"] - b["energy"])


def row(k: int, rec: dict[str, Any], cols: list[str]) -> str:
    """One printed line of a move."""
    parts = [f"{k:>4}", f"{rec['e_ref']:>9.4f}"]
    if rec.get("status_ref_invalid"):
        return " ".join(parts) + "  reference invalid (status 3), not compared"
    for c in cols:
        r = rec[c]
        parts.append(f"{r['energy']:>9.4f} {r['time']:>6.2f}")
        if c.startswith("bound"):
            solved = r.get("status", "Solve_Succeeded") == "Solve_Succeeded"
            parts.append((" ok" if solved else " acc") if r["success"] else " NC")
            if r.get("clearance_points"):  # the clearance was a constraint of this bound
                parts.append("c")
            if r.get("clearance_issue"):
                parts.append("!")
        else:
            parts.append(f" {r['status']}")
            s = share(rec, c)
            parts.append(f"{100 * s:>6.1f}%" if s is not None else "      ")
    return " ".join(parts)


def medians(recs: list[dict[str, Any]], cols: list[str]) -> list[str]:
    """Median energy, time and share of each column over the valid moves."""
    ok = [r for r in recs if not r.get("status_ref_invalid")]
    out = [f"  valid moves: {len(ok)} of {len(recs)}"]
    for c in cols:
        t = statistics.median(r[c]["time"] for r in ok) if ok else float("nan")
        t_max = max((r[c]["time"] for r in ok), default=float("nan"))
        line = f"  {c:<18} median time {t:6.2f} s (max {t_max:.2f})"
        shares = [s for s in (share(r, c) for r in ok) if s is not None and c != "bound_a"]
        if shares:
            line += f", median share of bound (a)'s saving {100 * statistics.median(shares):5.1f} %"
        shares_b = [s for s in (share(r, c, "bound_b") for r in ok) if s is not None]
        if c.endswith("reshaped") and shares_b:
            line += f", of bound (b)'s {100 * statistics.median(shares_b):5.1f} %"
        if not c.startswith("bound"):
            early = sum(r[c]["status"] != 0 for r in ok)
            line += f", status != 0: {early}"
        else:
            line += f", not converged: {sum(not r[c]['success'] for r in ok)}"
            constrained = sum(bool(r[c].get("clearance_points")) for r in ok)
            line += f", clearance a constraint (c): {constrained}"
            line += (
                f", clearance not kept (!): {sum(bool(r[c].get('clearance_issue')) for r in ok)}"
            )
        out.append(line)
    return out


def main(argv: list[str] | None = None) -> int:
    """Print the table (and write the JSON)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--arms", default="ur5,panda")
    ap.add_argument("--moves", type=int, default=10)
    ap.add_argument("--seed", type=int, default=11)
    ap.add_argument("--reshaped", action="store_true", help="also reshape the bottleneck")
    ap.add_argument(
        "--fast", action="store_true", help="also the piecewise-linear law's fast search"
    )
    ap.add_argument("--bound", default="", help="bound variants to run, e.g. 'a' or 'a,b'")
    ap.add_argument(
        "--warm-start", action="store_true", help="bounds start at the piecewise-linear optimum"
    )
    ap.add_argument("--json", type=Path, help="write every record here")
    args = ap.parse_args(argv)
    laws = ["double-trapezoid", "piecewise-linear"] + (["reshaped"] if args.reshaped else [])
    if args.fast:
        laws += ["fast"] + (["fast-reshaped"] if args.reshaped else [])
    bounds = [b for b in args.bound.split(",") if b]
    cols = laws + [f"bound_{b}" for b in bounds]
    out: dict[str, Any] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for arm in args.arms.split(","):
            robot = bench_arms.robot_for(arm, Path(tmp))
            moves = bench_arms.random_moves(robot, args.moves, args.seed)
            ptpopt.optimize(robot, *moves[0], law="piecewise-linear")  # warm-up
            print(f"{arm}: {args.moves} moves, seed {args.seed}; per column: E [J], time [s], "
                  "status, share of bound (a)'s saving")  # fmt: skip
            print("move     E_ref  " + "  ".join(f"{c:>19}" for c in cols))
            recs = []
            for k, (q0, q1) in enumerate(moves):
                rec = one_move(robot, q0, q1, laws, bounds, args.warm_start)
                recs.append(rec)
                print(row(k, rec, cols), flush=True)
            print("\n".join(medians(recs, cols)))
            out[arm] = recs
    if args.json:
        tmp_path = args.json.with_suffix(".tmp")
        tmp_path.write_text(json.dumps(out, indent=1))
        tmp_path.replace(args.json)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
