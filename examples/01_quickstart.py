"""Quick start: optimise one move of the paper's arm and print what changed.

Run: ``python examples/01_quickstart.py``
"""

from __future__ import annotations

import ptpopt


def main() -> None:
    """Load the bundled 2R arm, optimise the paper's task, print the result."""
    robot = ptpopt.load_robot("planar_2r")  # vertical plane, gravity on
    q_start = ptpopt.planar_ik(robot, (0.300, 0.0), "righty")  # [m] -> [rad]
    q_goal = ptpopt.planar_ik(robot, (0.0, 0.400), "righty")
    result = ptpopt.optimize(robot, q_start, q_goal)
    print(result.summary())
    q, v, a = result.optimal.at_time(0.5 * result.duration)  # [rad], [rad/s], [rad/s^2]
    print(f"at T/2: q = {q.round(4)} rad, v = {v.round(4)} rad/s")
    print(
        f"peak speeds {result.optimal.peak_speed().round(4)} <= limits "
        f"{robot.velocity_limit.round(4)} rad/s"
    )


if __name__ == "__main__":
    main()
