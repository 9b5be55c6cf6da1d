"""The paper's four cases (Tables 2-4) on the bundled planar 2R arm.

Task (Table 2): the tip moves from (300, 0) mm to (0, 400) mm in the arm's
plane. Cases (Table 3): righty or lefty elbow, with gravity (vertical plane)
or without (horizontal plane). :data:`TABLE4` holds the paper's published
results for comparison; see the README for why its absolute energies cannot
be reproduced from Table 1 while the relative savings can be compared.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .kinematics import planar_ik
from .optimize import optimize
from .result import Result
from .robot import Robot, load_robot

START_XY = (0.300, 0.0)
"""Start of the tip in the plane, [m] (Table 2)."""

GOAL_XY = (0.0, 0.400)
"""Goal of the tip in the plane, [m] (Table 2)."""


@dataclass(frozen=True)
class PaperCase:
    """One case of Table 3, with the paper's Table 4 row.

    Attributes:
        label: ``"a"`` to ``"d"``.
        elbow: ``"righty"`` or ``"lefty"``.
        gravity: Vertical plane (gravity on) or horizontal.
        paper_e_ref: Paper's reference energy [mJ].
        paper_e_opt: Paper's optimal energy [mJ].
        paper_saving: Paper's saving [%].
        paper_h1: Paper's ``h1`` [rad/s].
        paper_alpha: Paper's ``alpha`` [s].
    """

    label: str
    elbow: str
    gravity: bool
    paper_e_ref: float
    paper_e_opt: float
    paper_saving: float
    paper_h1: float
    paper_alpha: float


TABLE4 = (
    PaperCase("a", "righty", True, 618.4, 502.1, 19, 2.40, 0.496),
    PaperCase("b", "righty", False, 406.8, 336.9, 17, 2.23, 0.346),
    PaperCase("c", "lefty", True, 74.3, 66.5, 11, -4.10, 0.478),
    PaperCase("d", "lefty", False, 103.5, 100.7, 3, -0.79, 0.245),
)
"""The paper's Table 4 (energies in mJ as published)."""


def case_robot_and_move(case: PaperCase) -> tuple[Robot, np.ndarray, np.ndarray]:
    """The bundled 2R arm for a case, and its start and goal in [rad]."""
    robot = load_robot("planar_2r", gravity=case.gravity)
    return robot, planar_ik(robot, START_XY, case.elbow), planar_ik(robot, GOAL_XY, case.elbow)


def run_paper(**options: Any) -> list[tuple[PaperCase, Robot, Result]]:
    """Optimise the four cases; ``options`` go to :func:`ptpopt.optimize`."""
    out = []
    robots: dict[bool, Robot] = {}
    for case in TABLE4:
        if case.gravity not in robots:
            robots[case.gravity] = load_robot("planar_2r", gravity=case.gravity)
        robot = robots[case.gravity]
        q0 = planar_ik(robot, START_XY, case.elbow)
        q1 = planar_ik(robot, GOAL_XY, case.elbow)
        out.append((case, robot, optimize(robot, q0, q1, **options)))
    return out


def table(results: list[tuple[PaperCase, Robot, Result]]) -> str:
    """Table 4 layout: our numbers beside the paper's."""
    head = (
        f"{'case':<5}{'elbow':<7}{'g':<4}| {'E_ref [J]':>10}{'E_opt [J]':>10}{'saving':>8}"
        f"{'h1 [rad/s]':>11}{'alpha [s]':>10}{'T [s]':>7} | paper: {'E_ref':>6}{'E_opt':>7}"
        f" [mJ]{'saving':>7}{'h1':>6}{'alpha':>7}"
    )
    lines = [head, "-" * len(head)]
    for case, _, res in results:
        p = res.parameters[0] if res.parameters else None
        h1 = f"{p.h1:>11.3f}" if p else f"{'-':>11}"
        al = f"{p.alpha:>10.3f}" if p else f"{'-':>10}"
        lines.append(
            f"({case.label})  {case.elbow:<7}{'yes' if case.gravity else 'no':<4}| "
            f"{res.energy_ref:>10.3f}{res.energy_opt:>10.3f}{res.saving_percent:>7.1f}%"
            f"{h1}{al}{res.duration:>7.3f} | {case.paper_e_ref:>13.1f}{case.paper_e_opt:>7.1f}"
            f"{case.paper_saving:>10.0f}%{case.paper_h1:>6.2f}{case.paper_alpha:>7.3f}"
        )
    mean = np.mean([res.saving_percent for _, _, res in results])
    lines.append(f"mean saving: ours {mean:.1f} %, paper 12.5 %")
    return "\n".join(lines)
