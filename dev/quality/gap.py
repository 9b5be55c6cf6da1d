#!/usr/bin/env python3
"""Where the saving left on the table sits (issue 15, item 1): the bound's motion, joint by joint.

For seeded random moves (the moves of ``dev/bench/bench_arms.py``: seed 11,
each joint in 20-80 % of its range) until ``--valid`` moves per arm have a
valid reference, this runs the paper's law, the piecewise-linear law and the
optimal-control bound (variant a, bottleneck kept; needs casadi) and prints,
per move and joint:

- each motor's energy [J] under the reference, the piecewise-linear law and
  the bound, and the joint's share of the gap ``E_pl - E_bound``;
- each motion's largest excursion from the reference, ``max |q - q_ref|``
  [rad], and its peak speed over the limit;

and per move what the bound's motion does that the planner would refuse
(sampled at ``--samples`` instants): the smallest distance to a position
limit, the smallest collision distance (the bound has no collision
constraint; the planner keeps ``DEFAULT_CLEARANCE``), the peak speed ratio.
Then, per arm, which joints carry the gap (the median share per joint rank
and the joints that carry most of it most often). ``--json PATH`` writes
every record.

Run: ``python dev/quality/gap.py [--arms ur5,panda] [--valid 10] [--nodes 120] [--json out.json]``
(about a minute per move: the bound dominates).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))

import bench_arms  # noqa: E402

import ptpopt  # noqa: E402
from ptpopt.collision import DEFAULT_CLEARANCE  # noqa: E402


def joint_energies(breakdown: Any) -> np.ndarray:
    """Per-motor drawn energy [J] of an :class:`EnergyBreakdown`."""
    return np.array([j.total for j in breakdown.joints])


def motion_stats(robot: Any, q: np.ndarray, v: np.ndarray, q_ref: np.ndarray) -> dict[str, Any]:
    """Excursion from the reference, speed ratio and limit margins of sampled motion."""
    lo, hi = robot.lower, robot.upper
    margin = np.minimum(q - lo, hi - q).min(axis=0)  # (nj,), inf for unbounded joints
    return {
        "excursion": np.abs(q - q_ref).max(axis=0).tolist(),
        "speed_ratio": (np.abs(v).max(axis=0) / robot.velocity_limit).tolist(),
        "limit_margin": [float(m) if np.isfinite(m) else None for m in margin],
    }


def one_move(
    robot: Any, checker: Any, q0: Any, q1: Any, samples: int, nodes: int
) -> dict[str, Any]:
    """Energies per joint and the three motions' statistics for one move."""
    from ptpopt.bound import energy_bound

    t0 = time.perf_counter()
    dt = ptpopt.optimize(robot, q0, q1)
    rec: dict[str, Any] = {"e_ref": dt.energy_ref, "status_dt": int(dt.status)}
    if dt.status == 3:
        rec["invalid"] = True
        return rec
    pl = ptpopt.optimize(robot, q0, q1, law="piecewise-linear")
    b = energy_bound(robot, q0, q1, variant="a", nodes=nodes)
    T = dt.duration
    t = np.linspace(0.0, T, samples)
    q_ref, v_ref, _ = dt.reference.at_time(t)
    motions = {
        "double-trapezoid": dt.optimal.at_time(t)[:2],
        "piecewise-linear": pl.optimal.at_time(t)[:2],
        "bound": b.at_time(t)[:2],
    }
    e = {
        "reference": joint_energies(dt.breakdown_ref),
        "double-trapezoid": joint_energies(dt.breakdown_opt),
        "piecewise-linear": joint_energies(pl.breakdown_opt),
        "bound": np.asarray(b.joint_energy, dtype=float),
    }
    rec.update(
        joints=list(robot.joint_names),
        bottleneck=list(dt.bottleneck),
        energy={k: v.tolist() for k, v in e.items()},
        total={
            "double-trapezoid": dt.energy_opt,
            "piecewise-linear": pl.energy_opt,
            "bound": b.energy,
        },
        bound_success=bool(b.success),
        bound_status=b.status,
        status_pl=int(pl.status),
        motions={k: motion_stats(robot, q, v, q_ref) for k, (q, v) in motions.items()},
        min_distance={
            k: float(np.min(checker.min_distance(q))) if checker is not None else None
            for k, (q, _) in motions.items()
        },
        clearance=DEFAULT_CLEARANCE,
        wall=time.perf_counter() - t0,
    )
    return rec


def gap_shares(rec: dict[str, Any]) -> np.ndarray:
    """Each joint's share of ``E_pl - E_bound`` (sums to 1 when the gap is positive)."""
    d = np.array(rec["energy"]["piecewise-linear"]) - np.array(rec["energy"]["bound"])
    total = d.sum()
    return d / total if abs(total) > 1e-12 else np.zeros_like(d)


def print_move(k: int, rec: dict[str, Any]) -> None:
    """One move's table."""
    if rec.get("invalid"):
        print(f"move {k}: reference invalid (status 3), skipped")
        return
    tot = rec["total"]
    gap = tot["piecewise-linear"] - tot["bound"]
    print(
        f"move {k}: E_ref {rec['e_ref']:.3f} J, double-trapezoid {tot['double-trapezoid']:.3f}, "
        f"piecewise-linear {tot['piecewise-linear']:.3f} (status {rec['status_pl']}), "
        f"bound {tot['bound']:.3f} ({rec['bound_status']}); gap pl-bound {gap:+.3f} J "
        f"= {100 * gap / rec['e_ref']:+.2f} % of E_ref; bottleneck {', '.join(rec['bottleneck'])}"
    )
    print(
        f"  {'joint':<22}{'E_ref':>9}{'E_pl':>9}{'E_bound':>9}{'share':>8}"
        f"{'exc_pl':>8}{'exc_b':>8}{'v/vl_b':>8}{'lim_b':>8}"
    )
    shares = gap_shares(rec)
    m_pl, m_b = rec["motions"]["piecewise-linear"], rec["motions"]["bound"]
    for j, name in enumerate(rec["joints"]):
        lim = m_b["limit_margin"][j]
        print(
            f"  {name:<22}{rec['energy']['reference'][j]:9.3f}"
            f"{rec['energy']['piecewise-linear'][j]:9.3f}{rec['energy']['bound'][j]:9.3f}"
            f"{100 * shares[j]:7.1f}%{m_pl['excursion'][j]:8.3f}{m_b['excursion'][j]:8.3f}"
            f"{m_b['speed_ratio'][j]:8.3f}{'   -' if lim is None else f'{lim:8.3f}'}"
        )
    dist = rec["min_distance"]
    if dist["bound"] is not None:
        print(
            f"  min collision distance [m]: reference-kept planner {dist['piecewise-linear']:.4f}"
            f" (pl), {dist['double-trapezoid']:.4f} (dt), bound {dist['bound']:.4f}"
            f"{'  <- below the planner clearance' if dist['bound'] < rec['clearance'] else ''}"
        )


def summary(arm: str, recs: list[dict[str, Any]]) -> None:
    """Which joints carry the gap, over the valid moves of one arm."""
    valid = [r for r in recs if not r.get("invalid")]
    if not valid:
        return
    names = valid[0]["joints"]
    shares = np.array([gap_shares(r) for r in valid])
    top = Counter(names[int(np.argmax(s))] for s in shares)
    print(f"{arm}: {len(valid)} valid moves")
    print("  median share of the gap per joint: " + ", ".join(
        f"{n} {100 * statistics.median(shares[:, j]):.0f}%" for j, n in enumerate(names)
    ))  # fmt: skip
    most = ", ".join(f"{n} x{c}" for n, c in top.most_common())
    print(f"  joint carrying most of the gap: {most}")
    gaps = [(r["total"]["piecewise-linear"] - r["total"]["bound"]) / r["e_ref"] for r in valid]
    print(f"  gap pl - bound, % of E_ref: median {100 * statistics.median(gaps):.2f}, "
          f"max {100 * max(gaps):.2f}")  # fmt: skip
    collide = [r for r in valid if r["min_distance"]["bound"] is not None
               and r["min_distance"]["bound"] < r["clearance"]]  # fmt: skip
    print(f"  bound motions closer than the clearance: {len(collide)} of {len(valid)}")
    ratio = max(max(r["motions"]["bound"]["speed_ratio"]) for r in valid)
    print(f"  bound's largest speed ratio: {ratio:.4f}; not converged: "
          f"{sum(not r['bound_success'] for r in valid)} of {len(valid)}")  # fmt: skip
    exc = np.array([r["motions"]["bound"]["excursion"] for r in valid])
    exc_pl = np.array([r["motions"]["piecewise-linear"]["excursion"] for r in valid])
    print("  median excursion from the reference [rad], bound | pl: " + ", ".join(
        f"{n} {np.median(exc[:, j]):.2f}|{np.median(exc_pl[:, j]):.2f}" for j, n in enumerate(names)
    ))  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    """Run the comparison and print the tables."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--arms", default="ur5,panda")
    ap.add_argument("--valid", type=int, default=10, help="moves with a valid reference per arm")
    ap.add_argument("--seed", type=int, default=11)
    ap.add_argument("--samples", type=int, default=2001)
    ap.add_argument("--nodes", type=int, default=120, help="intervals of the bound's finest mesh")
    ap.add_argument("--json", type=Path)
    args = ap.parse_args(argv)
    from ptpopt.collision import CollisionChecker

    out: dict[str, Any] = {"seed": args.seed, "arms": {}}
    print(f"dev/quality/gap.py, seed {args.seed}, ptpopt {ptpopt.__version__}")
    for arm in args.arms.split(","):
        with tempfile.TemporaryDirectory() as tmp:
            robot = bench_arms.robot_for(arm, Path(tmp))
            checker = CollisionChecker.for_robot(robot)
            moves = bench_arms.random_moves(robot, 4 * args.valid, args.seed)
            recs: list[dict[str, Any]] = []
            for k, (q0, q1) in enumerate(moves):
                rec = one_move(robot, checker, q0, q1, args.samples, args.nodes)
                rec["index"] = k
                recs.append(rec)
                print_move(k, rec)
                sys.stdout.flush()
                if sum(not r.get("invalid") for r in recs) >= args.valid:
                    break
            summary(arm, recs)
            out["arms"][arm] = recs
    if args.json:
        args.json.write_text(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
