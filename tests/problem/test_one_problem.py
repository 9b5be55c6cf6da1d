"""One PTPProblem for the planner and the bound: ``optimize(problem)``, ``energy_bound``."""

from __future__ import annotations

import numpy as np
import pytest

import ptpopt
from ptpopt.exceptions import InvalidInputError
from ptpopt.optimize.piecewise_linear import PiecewiseLinearOptions
from ptpopt.problem import as_problem, build_problem

from ..conftest import require

R2_MOVE = ([-0.68, 1.91], [1.07, 1.32])  # the README's planar_2r move


@pytest.fixture(scope="module")
def robot() -> ptpopt.Robot:
    return ptpopt.load_robot("planar_2r")


@pytest.mark.parametrize("law", ["double-trapezoid", "piecewise-linear-fast"])
def test_optimize_takes_the_problem_and_returns_the_same_result(robot, law) -> None:  # type: ignore[no-untyped-def]
    kw: dict = {"law": law}
    if law == "piecewise-linear-fast":
        require("casadi")
        kw = {"law": "piecewise-linear", "law_options": PiecewiseLinearOptions(search="fast")}
    problem = build_problem(robot, *R2_MOVE, accel_fraction=0.3)
    a = ptpopt.optimize(problem, collision=False, **kw)
    b = ptpopt.optimize(robot, *R2_MOVE, accel_fraction=0.3, collision=False, **kw)
    assert a.success and a.saving > 0, a.message
    assert (a.energy_ref, a.energy_opt, a.duration, a.nfev) == (
        b.energy_ref, b.energy_opt, b.duration, b.nfev,
    )  # fmt: skip
    np.testing.assert_array_equal(a.x, b.x)
    assert a.options == b.options


def test_a_stretched_problem_keeps_its_duration_and_records_its_options(robot) -> None:  # type: ignore[no-untyped-def]
    base = build_problem(robot, *R2_MOVE)
    problem = build_problem(robot, *R2_MOVE, duration=1.2 * base.duration, optimize_stationary=True)
    res = ptpopt.optimize(problem, collision=False)
    same = ptpopt.optimize(
        robot, *R2_MOVE, duration=1.2 * base.duration, optimize_stationary=True, collision=False
    )
    assert res.duration == problem.duration == 1.2 * base.duration
    assert res.energy_opt == same.energy_opt and res.options == same.options
    assert res.options["optimize_stationary"] is True


@pytest.mark.parametrize(
    "given, word",
    [
        ({"q_start": R2_MOVE[0], "q_goal": R2_MOVE[1]}, "q_start/q_goal"),
        ({"duration": 3.0}, "duration"),
        ({"accel_fraction": 0.25}, "accel_fraction"),
        ({"optimize_stationary": True}, "optimize_stationary"),
    ],
)
def test_a_problem_with_a_keyword_it_fixes_is_refused(robot, given, word) -> None:  # type: ignore[no-untyped-def]
    problem = build_problem(robot, *R2_MOVE)
    with pytest.raises(InvalidInputError, match=f"a PTPProblem already fixes {word}"):
        ptpopt.optimize(problem, **given)


def test_a_robot_needs_both_configurations(robot) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(InvalidInputError, match="q_start and q_goal are required"):
        ptpopt.optimize(robot, R2_MOVE[0])
    with pytest.raises(InvalidInputError, match="q_start and q_goal are required"):
        as_problem(robot, None, R2_MOVE[1])


def test_the_bound_takes_the_same_problem(robot) -> None:  # type: ignore[no-untyped-def]
    require("casadi")
    from ptpopt.bound import energy_bound

    problem = build_problem(robot, *R2_MOVE)
    a = energy_bound(problem, nodes=20, levels=1, collision=False)
    b = energy_bound(robot, *R2_MOVE, nodes=20, levels=1, collision=False)
    assert a.energy == b.energy and a.duration == b.duration == problem.duration
    # a problem can carry what the robot's form cannot: a longer cycle time
    slow = build_problem(robot, *R2_MOVE, duration=1.5 * problem.duration)
    c = energy_bound(slow, nodes=20, levels=1, collision=False)
    assert c.duration == slow.duration
    q, v, _ = c.at_time(np.array([0.0, slow.duration]))
    np.testing.assert_allclose(q, [R2_MOVE[0], R2_MOVE[1]], atol=1e-9)
    np.testing.assert_allclose(v, 0.0, atol=1e-12)
    assert c.energy_ref == pytest.approx(ptpopt.energy(robot, slow.reference).total, rel=1e-6)
    with pytest.raises(InvalidInputError, match="a PTPProblem already fixes accel_time"):
        energy_bound(problem, accel_time=0.1)
