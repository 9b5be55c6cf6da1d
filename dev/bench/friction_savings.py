"""What joint friction does to the saving: the same seeded moves with and without it.

For each arm and law, on the seeded random moves of ``dev/bench/bench_arms.py``
(every joint uniform in 20-80 % of its range), three numbers per move:

- ``blind``: the saving the frictionless model claims (``--no-friction``);
- ``blind+f``: that same frictionless optimum, evaluated with friction
  against the reference with friction: what it really saves on the arm;
- ``aware``: the optimum of the search with friction in its model;
- with ``--bound``: bound (a) with friction, the least energy of any smooth
  motion with the planner's constraints, as a saving.

``friction share`` is the reference's work against friction over its drawn
energy: above 100 % where gravity, not the supply, pays part of that work.

A negative saving means the motion costs more than the reference. The
friction comes from the arm's drive file (the bundled one, or ``--drives
ARM=FILE.toml`` to overlay the friction fields of another), with
``--scale S`` multiplying every friction torque (0.25: a quarter).

Run: ``python dev/bench/friction_savings.py [--arms ur5,panda] [--moves 9] [--seed 11]
[--laws double-trapezoid,piecewise-linear-fast] [--drives ur5=f.toml] [--scale 1]
[--json out/friction.json]``. Prints one line per move and a median table.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import platform
import statistics
import sys
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_arms import law_keywords, random_moves  # noqa: E402

import ptpopt  # noqa: E402
from ptpopt.energy import energy  # noqa: E402
from ptpopt.model.drives import FRICTION_FIELDS, load_sidecar  # noqa: E402
from ptpopt.model.loader import load_robot  # noqa: E402


def with_friction(robot: Any, overlay: Path | None, scale: float) -> Any:
    """``robot`` with the friction fields of ``overlay`` (if given), scaled by ``scale``."""
    drives = dict(robot.drives)
    if overlay is not None:
        side = load_sidecar(overlay)
        for name, table in side.drives.items():
            fr = {k: float(v) for k, v in table.items() if k in FRICTION_FIELDS}
            drives[name] = dataclasses.replace(drives[name], **fr)
    scaled = ("viscous_friction", "coulomb_friction", "sigmoid_friction")
    drives = {
        n: dataclasses.replace(d, **{k: getattr(d, k) * scale for k in scaled})
        for n, d in drives.items()
    }
    return load_robot(robot.source, drives=drives, lock=dict(robot.locked))


def run_bound(robot_f: Any, q0: Any, q1: Any) -> dict[str, Any]:
    """Bound (a) with friction, the least energy of any smooth motion, as a saving [%]."""
    from ptpopt.bound import energy_bound

    ref = ptpopt.optimize(robot_f, q0, q1)
    if ref.status == 3:
        return {"status_aware": 3}
    b = energy_bound(robot_f, q0, q1, variant="a")
    e_ref = ref.energy_ref
    return {"status_aware": 0, "bound": 100.0 * (e_ref - b.energy) / e_ref}


def run_move(robot_f: Any, robot_0: Any, q0: Any, q1: Any, law: str) -> dict[str, Any]:
    """The three savings [%] of one move, and the friction-aware search's wall time."""
    kw = law_keywords(law)
    blind = ptpopt.optimize(robot_0, q0, q1, **kw)
    t0 = time.perf_counter()
    aware = ptpopt.optimize(robot_f, q0, q1, **kw)
    wall = time.perf_counter() - t0
    e_ref = aware.energy_ref
    e_blind = energy(robot_f, blind.optimal, atol=1e-9 * e_ref).total
    return {
        "status_blind": int(blind.status),
        "status_aware": int(aware.status),
        "blind": float(blind.saving_percent),
        "blind+f": 100.0 * (e_ref - e_blind) / e_ref,
        "aware": float(aware.saving_percent),
        "energy_ref_f": e_ref,
        "energy_ref_0": float(blind.energy_ref),
        "friction_share_ref": aware.friction_loss_ref / e_ref,
        "wall_aware": wall,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--arms", default="ur5,panda")
    ap.add_argument("--moves", type=int, default=9)
    ap.add_argument("--seed", type=int, default=11)
    ap.add_argument("--laws", default="double-trapezoid,piecewise-linear-fast")
    ap.add_argument("--drives", action="append", default=[], metavar="ARM=FILE.toml")
    ap.add_argument("--scale", type=float, default=1.0)
    ap.add_argument("--json", type=Path)
    ap.add_argument("--bound", action="store_true", help="also bound (a) with friction")
    a = ap.parse_args(argv)
    overlays = dict(s.split("=", 1) for s in a.drives)
    print(
        f"# friction_savings: {platform.node()} {platform.processor() or platform.machine()}, "
        f"python {platform.python_version()}, ptpopt {ptpopt.__version__}; seed {a.seed}, "
        f"{a.moves} moves, friction scale {a.scale}"
    )
    out: dict[str, Any] = {}
    for arm in a.arms.split(","):
        base = load_robot(arm)
        robot_f = with_friction(base, Path(overlays[arm]) if arm in overlays else None, a.scale)
        robot_0 = load_robot(arm, friction=False)
        if not any(d.has_friction for d in robot_f.drives.values()):
            print(f"# {arm}: no friction data (pass --drives {arm}=FILE.toml); skipped")
            continue
        moves = random_moves(base, a.moves, a.seed)
        for law in a.laws.split(","):
            rows = []
            for k, (q0, q1) in enumerate(moves):
                r = run_move(robot_f, robot_0, q0, q1, law)
                rows.append(r)
                print(
                    f"{arm:6s} {law:22s} move {k:2d}: blind {r['blind']:6.2f} %, "
                    f"blind+f {r['blind+f']:6.2f} %, aware {r['aware']:6.2f} % "
                    f"(friction {100 * r['friction_share_ref']:4.1f} % of E_ref, "
                    f"{r['wall_aware']:.2f} s)",
                    flush=True,
                )
            out[f"{arm}/{law}"] = rows
        if a.bound:
            rows = []
            for k, (q0, q1) in enumerate(moves):
                r = run_bound(robot_f, q0, q1)
                rows.append(r)
                if "bound" in r:
                    print(f"{arm:6s} {'bound (a)':22s} move {k:2d}: bound {r['bound']:6.2f} %")
            out[f"{arm}/bound"] = rows
    print(
        "\nValid moves only (a reference that collides or breaks a drive limit is left out).\n"
        "\n| arm / law | valid moves | median blind | median blind+f | blind+f < 0 | "
        "median aware | aware < 0 | aware < blind+f | median friction share of E_ref |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for key, every in out.items():
        rows = [r for r in every if r["status_aware"] != 3]
        if not rows:
            continue
        if key.endswith("/bound"):
            med_b = statistics.median(r["bound"] for r in rows)
            print(f"| {key} | {len(rows)} | | | | {med_b:.2f} % (bound) | | | |")
            continue
        med = {k: statistics.median(r[k] for r in rows) for k in ("blind", "blind+f", "aware")}
        share = statistics.median(r["friction_share_ref"] for r in rows)
        neg = sum(r["blind+f"] < -1e-9 for r in rows)
        worse = sum(r["aware"] < -1e-9 for r in rows)
        lost = sum(r["aware"] < r["blind+f"] - 1e-4 for r in rows)
        print(
            f"| {key} | {len(rows)} | {med['blind']:.2f} % | {med['blind+f']:.2f} % | {neg} | "
            f"{med['aware']:.2f} % | {worse} | {lost} | {100 * share:.1f} % |"
        )

    if a.json:
        a.json.parent.mkdir(parents=True, exist_ok=True)
        a.json.write_text(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
