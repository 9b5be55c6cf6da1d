"""Offline 3D replay of the paper's case (a): reference vs optimal motion.

Optimises case (a) of the paper (planar 2R arm, righty elbow, vertical plane
with gravity) and writes ``out/replay.html``: one self-contained page (no
server, no network) where the reference motion is a translucent blue ghost
and the optimal one is solid, with both end-effector paths. ``--all`` also
writes ``out/replay_paper.html`` with the four cases (a)-(d) on a 2 x 2
grid sharing one timeline.

Run: ``python examples/02_replay.py [--all] [--out out/replay.html]``
"""

from __future__ import annotations

import argparse
from pathlib import Path

from ptpopt.optimize import optimize
from ptpopt.outputs.replay import replay_html, replay_html_cases
from ptpopt.paper import TABLE4, case_robot_and_move, run_paper

OUT = Path(__file__).resolve().parent.parent / "out"
"""Run output, ignored by git."""


def main() -> None:
    """Optimise case (a) and write its replay (and the four cases with --all)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=OUT / "replay.html")
    parser.add_argument("--all", action="store_true", help="also write the four cases")
    args = parser.parse_args()

    case = TABLE4[0]
    robot, q_start, q_goal = case_robot_and_move(case)
    result = optimize(robot, q_start, q_goal)
    print(result.summary())
    path = replay_html(robot, result, args.out, title="Paper case (a): reference vs optimal")
    print(f"wrote {path} ({path.stat().st_size / 1e6:.2f} MB)")

    if args.all:
        cases = [
            (f"({c.label}) {c.elbow}, {'gravity' if c.gravity else 'no gravity'}", r, res)
            for c, r, res in run_paper()
        ]
        path = replay_html_cases(
            cases,
            args.out.with_name("replay_paper.html"),
            title="Paper cases (a)-(d): reference vs optimal",
        )
        print(f"wrote {path} ({path.stat().st_size / 1e6:.2f} MB)")


if __name__ == "__main__":
    main()
