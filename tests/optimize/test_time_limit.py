"""A time budget for the piecewise-linear searches: its own status, and what ran out."""

from __future__ import annotations

import json
import time
from pathlib import Path

import pytest

import ptpopt
from ptpopt.exceptions import InvalidInputError
from ptpopt.model.library import arm_spec
from ptpopt.optimize import PiecewiseLinearOptions, Status
from ptpopt.optimize.piecewise_linear import FAST_MAX_TIME

from ..cli_run import MOVE, one_error_line
from ..cli_run import ptpopt as run_cli

START, GOAL = [0.2, 0.5], [1.0, 1.2]


@pytest.fixture(scope="module")
def robot() -> ptpopt.Robot:
    return ptpopt.load_robot("planar_2r")


def _run(robot, **options):  # type: ignore[no-untyped-def]
    return ptpopt.optimize(robot, START, GOAL, law="piecewise-linear", collision=False,
                           law_options=PiecewiseLinearOptions(**options))  # fmt: skip


def test_an_exhausted_budget_in_the_thorough_search_returns_the_planners_optimum(robot) -> None:
    res = _run(robot, max_time=1e-9)
    planner = ptpopt.optimize(robot, START, GOAL, collision=False)
    assert res.status == Status.TIME_LIMIT and res.success
    assert res.options["time_limit_reached"] == "the piecewise-linear search"
    assert "time limit of 1e-09 s reached in the piecewise-linear search" in res.message
    assert res.energy_opt == pytest.approx(planner.energy_opt, rel=1e-12)
    assert res.energy_opt < res.energy_ref


def test_an_exhausted_budget_in_the_fast_search_returns_the_reference(robot) -> None:
    res = _run(robot, search="fast", max_time=1e-9)
    assert res.status == Status.TIME_LIMIT and res.success
    assert res.options["time_limit_reached"] == "the fast search"
    assert res.energy_opt == res.energy_ref and "returned the reference" in res.message


def test_a_budget_that_suffices_changes_nothing(robot) -> None:
    free = _run(robot, search="fast")
    timed = _run(robot, search="fast", max_time=FAST_MAX_TIME)
    assert free.status == timed.status == Status.OPTIMISED
    assert timed.energy_opt == free.energy_opt and timed.options["max_time"] == FAST_MAX_TIME


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan"), float("inf"), "10", True])
def test_bad_budgets_are_refused(bad) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(InvalidInputError, match="max_time must be a finite time > 0 s"):
        PiecewiseLinearOptions(max_time=bad)


def test_cli_time_limit_and_the_hand_over_note(tmp_path: Path) -> None:
    out = tmp_path / "r.json"
    p = run_cli("optimize", "planar_2r", *MOVE, "--law", "piecewise-linear", "--search", "fast",
                "--time-limit", "1e-9", "--json", str(out), "--no-collision")  # fmt: skip
    assert p.returncode == 0, p.stderr
    d = json.loads(out.read_text())
    assert d["status"] == 4 and "time limit" in p.stdout
    assert d["options"]["time_limit_reached"] == "the fast search"
    # a hand-over is said on stderr when it happens (here: the fast search does not
    # apply to a shared bus)
    p = run_cli("optimize", "planar_2r", *MOVE, "--law", "piecewise-linear", "--search", "fast",
                "--bus", "shared", "--no-collision")  # fmt: skip
    assert p.returncode == 0, p.stderr
    assert "ptpopt: note: fast search not available" in p.stderr
    assert "the thorough search runs" in p.stderr
    line = one_error_line(run_cli("optimize", "planar_2r", *MOVE, "--time-limit", "5"))
    assert "--time-limit needs --law piecewise-linear" in line


def test_an_ipopt_solve_stops_at_the_budget() -> None:
    """IPOPT is given the time left (its ``max_wall_time``): a fast search on a UR5
    move stops within its budget, not at the end of the solve."""
    spec = arm_spec("ur5")
    assert spec is not None
    ur5 = ptpopt.load_robot(spec.urdf, drives=spec.sidecar, lock=spec.lock)
    q0 = [-1.938413, -2.669209, -1.701910, 2.635444, -1.418802, 3.093677]
    q1 = [1.277455, 0.389989, -1.192013, 0.307731, -0.416707, -1.459716]

    def timed(max_time):  # type: ignore[no-untyped-def]
        t0 = time.perf_counter()
        o = PiecewiseLinearOptions(search="fast", max_time=max_time)
        res = ptpopt.optimize(ur5, q0, q1, law="piecewise-linear", collision=False, law_options=o)
        return res, time.perf_counter() - t0

    free, t_free = timed(None)
    assert free.status == Status.OPTIMISED and t_free > 0.3  # the premise: IPOPT takes a while
    res, t = timed(0.25 * t_free)
    assert (
        res.status == Status.TIME_LIMIT and res.options["time_limit_reached"] == "the fast search"
    )
    assert t < 0.6 * t_free, (t, t_free)
