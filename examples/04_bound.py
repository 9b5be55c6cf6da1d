"""How much of the available saving does the planner capture?

For each of the paper's four cases this prints the reference energy, the
planner's energy (:func:`ptpopt.optimize`), the direct-transcription bounds
(:func:`ptpopt.bound.energy_bound`, variants a and b), the share of the
available saving the planner captures, ``(E_ref - E_opt) / (E_ref - bound_a)``,
the certified quadrature tolerance, the mesh convergence and the timings.

Run: ``python examples/04_bound.py [--nodes 120] [--levels 2] [--ur5]``.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

import ptpopt
from ptpopt.bound import energy_bound
from ptpopt.optimize import optimize

L1, L2 = 0.3, 0.2  # [m], paper Tab. 1
START, GOAL = (0.3, 0.0), (0.0, 0.4)  # (x, z) in [m], paper Tab. 2


def ik_2r(x: float, z: float, elbow: int) -> np.ndarray:
    """Joint angles [rad] of the 2R arm reaching (x, z); elbow +1 righty, -1 lefty."""
    c2 = (x * x + z * z - L1 * L1 - L2 * L2) / (2 * L1 * L2)
    q2 = elbow * math.acos(c2)
    q1 = math.atan2(z, x) - math.atan2(L2 * math.sin(q2), L1 + L2 * math.cos(q2))
    return np.array([q1, q2])


CASES = {  # name: (elbow, gravity)
    "a": (+1, True),
    "b": (+1, False),
    "c": (-1, True),
    "d": (-1, False),
}


def paper_case(name: str) -> tuple[ptpopt.Robot, np.ndarray, np.ndarray]:
    """Robot, start and goal [rad] of the paper's case ``name`` (a-d)."""
    elbow, gravity = CASES[name]
    robot = ptpopt.load_robot("planar_2r", gravity=gravity)
    return robot, ik_2r(*START, elbow), ik_2r(*GOAL, elbow)


def main() -> None:
    """Print the table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--nodes", type=int, default=120, help="finest mesh intervals")
    ap.add_argument("--levels", type=int, default=2, help="mesh levels (halving)")
    ap.add_argument("--ur5", action="store_true", help="also time a 6-joint UR5 move")
    args = ap.parse_args()
    print(
        f"{'case':<5}{'E_ref':>9}{'E_opt':>9}{'bound a':>10}{'bound b':>10}{'share':>8}"
        f"{'tol a [J]':>11}{'mesh a [J]':>11}{'mesh b [J]':>11}"
        f"{'t_opt':>7}{'t_a':>7}{'t_b':>7}"
    )
    for name in CASES:
        robot, q0, q1 = paper_case(name)
        t0 = time.perf_counter()
        res = optimize(robot, q0, q1)
        t_opt = time.perf_counter() - t0
        ba = energy_bound(robot, q0, q1, variant="a", nodes=args.nodes, levels=args.levels)
        bb = energy_bound(robot, q0, q1, variant="b", nodes=args.nodes, levels=args.levels)
        share = (res.energy_ref - res.energy_opt) / (res.energy_ref - ba.energy)
        print(
            f"({name})  {res.energy_ref:9.4f}{res.energy_opt:9.4f}{ba.energy:10.4f}"
            f"{bb.energy:10.4f}{share:8.1%}{ba.tolerance:11.2e}{ba.mesh_change:11.2e}"
            f"{bb.mesh_change:11.2e}{t_opt:7.2f}{ba.wall_time:7.2f}{bb.wall_time:7.2f}"
        )
        for b in (ba, bb):
            levels = ", ".join(
                f"N={m.intervals}: {m.energy:.5f} J ({m.iterations} it, {m.wall_time:.1f} s)"
                for m in b.mesh
            )
            print(f"      {b.variant}: {levels}; {b.status}")
    if args.ur5:
        robot = ptpopt.load_robot("ur5")  # bundled sidecar: illustrative drive data
        q0 = np.array([0.0, -1.2, 1.0, -1.4, -1.5, 0.0])
        q1 = np.array([1.2, -0.6, 0.4, -1.0, -1.2, 0.8])
        t0 = time.perf_counter()
        res = optimize(robot, q0, q1)
        t_opt = time.perf_counter() - t0
        ba = energy_bound(robot, q0, q1, variant="a", nodes=args.nodes, levels=args.levels)
        print(
            f"UR5: E_ref {res.energy_ref:.4f} J, E_opt {res.energy_opt:.4f} J ({t_opt:.1f} s), "
            f"bound a {ba.energy:.4f} J (tol {ba.tolerance:.1e} J, mesh {ba.mesh_change:+.1e} J, "
            f"{ba.wall_time:.1f} s, {ba.status})"
        )
        for m in ba.mesh:
            print(
                f"      N={m.intervals}: {m.energy:.5f} J ({m.iterations} it, {m.wall_time:.1f} s)"
            )


if __name__ == "__main__":
    main()
