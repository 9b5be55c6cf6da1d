"""The paper's four cases (Tables 2-4) on the bundled planar 2R arm.

Task (Table 2): the tip moves from (300, 0) mm to (0, 400) mm in the arm's
plane. Cases (Table 3): righty or lefty elbow, with gravity (vertical plane)
or without (horizontal plane). :data:`TABLE4` holds the paper's published
results for comparison; see the README for why its absolute energies cannot
be reproduced from Table 1 while the relative savings can be compared.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from .bound import energy_bound
from .model.kinematics import planar_ik
from .model.loader import load_robot
from .model.robot import Robot
from .optimize import PiecewiseLinearOptions, optimize
from .optimize.piecewise_linear import DEFAULT_KNOTS
from .optimize.result import Result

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
    ours = f"{'E_ref':>9}{'E_opt':>9}{'saving':>8}{'h1':>8}{'alpha':>7}{'T':>7}"
    theirs = f"{'E_ref':>8}{'E_opt':>8}{'saving':>8}{'h1':>8}{'alpha':>7}"
    units = f"{'[J]':>9}{'[J]':>9}{'[%]':>8}{'[rad/s]':>8}{'[s]':>7}{'[s]':>7}"
    units_p = f"{'[mJ]':>8}{'[mJ]':>8}{'[%]':>8}{'[rad/s]':>8}{'[s]':>7}"
    head = f"{'case':<5}{'elbow':<7}{'gravity':<8}|{ours} | paper:{theirs}"
    lines = [head, f"{'':<20}|{units} |       {units_p}", "-" * len(head)]
    for case, _, res in results:
        p = res.parameters[0] if res.parameters else None
        h1 = f"{p.h1:>8.2f}" if p else f"{'-':>8}"
        al = f"{p.alpha:>7.3f}" if p else f"{'-':>7}"
        lines.append(
            f"({case.label})  {case.elbow:<7}{'on' if case.gravity else 'off':<8}|"
            f"{res.energy_ref:>9.3f}{res.energy_opt:>9.3f}{res.saving_percent:>8.1f}{h1}{al}"
            f"{res.duration:>7.3f} |       {case.paper_e_ref:>8.1f}{case.paper_e_opt:>8.1f}"
            f"{case.paper_saving:>8.0f}{case.paper_h1:>8.2f}{case.paper_alpha:>7.3f}"
        )
    mean = np.mean([res.saving_percent for _, _, res in results])
    lines.append(f"mean saving: ours {mean:.1f} %, paper 12.5 %")
    return "\n".join(lines)


def compare_laws(
    law: str = "piecewise-linear",
    *,
    knots: int | None = None,
    bound: bool = True,
    bound_nodes: int = 120,
    results: list[tuple[PaperCase, Robot, dict[str, Any]]] | None = None,
    progress: Callable[[str], Any] | None = None,
) -> str:
    """Per case: E_ref, the paper's law, a richer law, the reshaped bottleneck, the bounds.

    The share of the available saving is ``(E_ref - E) / (E_ref - bound)``:
    against bound (a) for the laws on the free joints, against bound (b)
    for the reshaped bottleneck.

    Args:
        law: The richer law (see :func:`ptpopt.available_laws`).
        knots: Its knot count (default: the law's own).
        bound: Also compute the bounds (needs casadi, ``ptpopt[bound]``).
        bound_nodes: Intervals of the bounds' finest mesh.
        results: If given, one ``(case, robot, {"paper": Result, "law": Result,
            "reshaped": Result, "bound_a": float, "bound_b": float})`` per case
            is appended to it (for files written from the same run).
        progress: Called with a short label after each finished step (per
            case: three optimisations, then two bounds with ``bound``):
            ``4 * (3 + 2 * bound)`` calls in all.

    Returns:
        The table as text.
    """
    import time

    def timed(fn: Any, *args: Any, what: str = "", **kwargs: Any) -> tuple[Any, float]:
        t0 = time.perf_counter()
        out = fn(*args, **kwargs)
        if progress is not None:
            progress(what)
        return out, time.perf_counter() - t0

    richer = PiecewiseLinearOptions(knots=DEFAULT_KNOTS if knots is None else knots)
    reshaped = dataclasses.replace(richer, reshape_bottleneck=True)
    head = (
        f"{'case':<5}{'E_ref':>9}{'E_paper':>9}{'E_' + law[:4]:>9}{'E_resh':>9}{'bound a':>9}"
        f"{'bound b':>9} | {'paper/a':>8}{'law/a':>8}{'resh/b':>8} | "
        f"{'t_paper':>8}{'t_law':>8}{'t_resh':>8}"
    )
    lines = [
        f"energies in [J], times in [s]; share = (E_ref - E) / (E_ref - bound); law: {law}",
        head,
        "-" * len(head),
    ]
    for case in TABLE4:
        robot, q0, q1 = case_robot_and_move(case)
        tag = f"({case.label})"
        paper, t_p = timed(optimize, robot, q0, q1, what=f"{tag} paper's law")
        rich, t_r = timed(optimize, robot, q0, q1, law=law, law_options=richer, what=f"{tag} {law}")
        resh, t_s = timed(
            optimize, robot, q0, q1, law=law, law_options=reshaped,
            what=f"{tag} reshaped bottleneck",
        )  # fmt: skip
        e_ref = paper.energy_ref
        ea = eb = float("nan")
        if bound:
            for variant in ("a", "b"):
                b, _ = timed(
                    energy_bound, robot, q0, q1, variant=variant, nodes=bound_nodes,
                    what=f"{tag} bound ({variant})",
                )  # fmt: skip
                ea, eb = (b.energy, eb) if variant == "a" else (ea, b.energy)

        if results is not None:
            results.append(
                (
                    case,
                    robot,
                    {"paper": paper, "law": rich, "reshaped": resh, "bound_a": ea, "bound_b": eb},
                )
            )

        def share(e: float, b: float, e_ref: float = e_ref) -> str:
            return f"{(e_ref - e) / (e_ref - b):8.1%}" if np.isfinite(b) else f"{'-':>8}"

        lines.append(
            f"({case.label})  {e_ref:9.4f}{paper.energy_opt:9.4f}{rich.energy_opt:9.4f}"
            f"{resh.energy_opt:9.4f}{ea:9.4f}{eb:9.4f} | "
            f"{share(paper.energy_opt, ea)}{share(rich.energy_opt, ea)}"
            f"{share(resh.energy_opt, eb)} | {t_p:8.3f}{t_r:8.3f}{t_s:8.3f}"
        )
    return "\n".join(lines)
