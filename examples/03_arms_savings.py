"""Energy saving on one example move of every bundled example-robot-data arm.

For each arm of :func:`ptpopt.model.library.bundled_arm_names` the script loads the
URDF with its (illustrative) drive sidecar, optimises one joint-space move
at unchanged cycle time and prints a table. The last column is the smallest
self-collision clearance of the optimised motion in [mm] (sampled every
10 ms, convex hulls); the optimiser does not yet constrain it.

Run: ``python examples/03_arms_savings.py``
"""

from __future__ import annotations

import math
import time

import numpy as np

from ptpopt import PtpoptError, load_robot
from ptpopt.collision import CollisionChecker
from ptpopt.model.library import arm_spec, bundled_arm_names
from ptpopt.optimize import optimize

DEG = math.pi / 180
UR_MOVE = (
    (0.0, -90 * DEG, 90 * DEG, -90 * DEG, -90 * DEG, 0.0),
    (70 * DEG, -60 * DEG, 70 * DEG, -100 * DEG, -90 * DEG, 30 * DEG),
)

MOVES: dict[str, tuple[tuple[float, ...], tuple[float, ...]]] = {
    # start and goal in [rad], within the URDF limits, a few joints moving
    "ur3": UR_MOVE,
    "ur5": UR_MOVE,
    "ur10": UR_MOVE,
    "panda": (
        (0.0, -45 * DEG, 0.0, -135 * DEG, 0.0, 90 * DEG, 45 * DEG),
        (45 * DEG, -10 * DEG, 15 * DEG, -115 * DEG, 0.0, 110 * DEG, 45 * DEG),
    ),
    "xarm7": (
        (0.0, 0.0, 0.0, 0.5, 0.0, 0.5, 0.0),
        (60 * DEG, 25 * DEG, 0.0, 70 * DEG, 0.0, 45 * DEG, 20 * DEG),
    ),
    "kinova": (
        tuple(d * DEG for d in (275, 175, 78, 243, 83, 75)),
        tuple(d * DEG for d in (320, 200, 100, 243, 100, 75)),
    ),
    "z1": (
        (0.0, 0.8, -0.8, 0.0, 0.0, 0.0),
        (60 * DEG, 85 * DEG, -70 * DEG, 15 * DEG, 30 * DEG, 0.0),
    ),
}


def main() -> None:
    """Print the savings table."""
    header = (
        f"{'arm':<8}{'n':>3}{'T [s]':>8}  {'bottleneck':<22}{'E_ref [J]':>10}"
        f"{'E_opt [J]':>10}{'saving [%]':>11}{'time [ms]':>10}{'clear [mm]':>11}"
    )
    print(header)
    print("-" * len(header))
    for name in bundled_arm_names():
        spec = arm_spec(name)
        if spec is None:  # not reachable: the name comes from the registry
            continue
        try:
            robot = load_robot(spec.urdf, drives=spec.sidecar, lock=dict(spec.lock))
        except PtpoptError as err:
            print(f"{name:<8}load failed: {err}")
            continue
        q0, q1 = (np.array(q) for q in MOVES[name])
        t0 = time.perf_counter()
        res = optimize(robot, q0, q1)
        ms = 1e3 * (time.perf_counter() - t0)
        check = CollisionChecker(robot).check_trajectory(res.optimal, dt=0.01)
        print(
            f"{name:<8}{robot.n_joints:>3}{res.duration:>8.3f}  "
            f"{','.join(res.bottleneck):<22}{res.energy_ref:>10.2f}{res.energy_opt:>10.2f}"
            f"{res.saving_percent:>11.2f}{ms:>10.0f}{1e3 * check.min_distance:>11.0f}"
        )


if __name__ == "__main__":
    main()
