"""The piecewise-linear law's start from the direct transcription (issue 15, item 2).

The transcription (IPOPT, exact Hessian) leaves the double trapezoid's basin
where SLSQP alone does not; these tests check that it is used where it
applies, falls back where it cannot, and what it buys on a Panda move.
"""

from __future__ import annotations

import dataclasses
import importlib

import numpy as np
import pytest

import ptpopt
from ptpopt.energy import EnergyModel
from ptpopt.exceptions import InvalidInputError
from ptpopt.optimize import optimize
from ptpopt.optimize.piecewise_linear import DEFAULT_KNOTS, FELL_BACK, PiecewiseLinearOptions
from ptpopt.optimize.piecewise_linear import start as ts
from ptpopt.optimize.piecewise_linear.knots import knot_times, trajectory_from_knots
from ptpopt.paper import TABLE4, case_robot_and_move

from ..conftest import require

require("casadi")  # the start's solver (ptpopt[bound]); fails under CI when missing

SPEED_EPS = 1e-9  # relative slack on the speed limit

# Panda move 0 of dev/quality/quality.py (seed 11), rounded to 0.1 mrad
PANDA_Q0 = [-1.2914, -0.0015, 0.3529, -2.4197, -1.2241, 2.8361, -1.4935]
PANDA_Q1 = [-1.2872, 0.9484, 0.4238, -1.8068, 0.0396, 2.2359, -0.7812]


def _case(label: str):
    case = next(c for c in TABLE4 if c.label == label)
    return case_robot_and_move(case)


def test_used_by_default_and_recorded() -> None:
    robot, q0, q1 = _case("b")
    res = optimize(robot, q0, q1, law="piecewise-linear")
    assert res.options["transcription_start_used"] is True
    assert "transcription start: IPOPT Solve_Succeeded" in res.message
    off = optimize(
        robot, q0, q1, law="piecewise-linear",
        law_options=PiecewiseLinearOptions(transcription_start=False),
    )  # fmt: skip
    assert off.options["transcription_start_used"] is False
    assert "transcription" not in off.message
    # on the paper's case the two starts end at the same optimum (measured: equal to 1e-5 J)
    assert res.energy_opt == pytest.approx(off.energy_opt, rel=1e-4)


@pytest.mark.parametrize("label", [c.label for c in TABLE4])
def test_the_contract_holds_from_the_start(label: str) -> None:
    """Speed limit, T, start and goal of the result, as for every law."""
    robot, q0, q1 = _case(label)
    res = optimize(robot, q0, q1, law="piecewise-linear")
    assert res.options["transcription_start_used"] is True
    t = np.linspace(0.0, res.duration, 4001)
    q, v, _ = res.optimal.at_time(t)
    assert np.all(np.abs(v) <= robot.velocity_limit * (1 + SPEED_EPS))
    np.testing.assert_allclose(q[0], q0, atol=1e-12)
    np.testing.assert_allclose(q[-1], q1, atol=1e-12)
    assert res.duration == res.reference.duration
    assert res.energy_opt <= res.energy_ref


def test_falls_back_when_ipopt_gives_nothing_usable(monkeypatch) -> None:
    start = importlib.import_module("ptpopt.optimize.piecewise_linear.start")

    solve = start.solve_mesh

    def infeasible(*args, **kwargs):
        return dataclasses.replace(solve(*args, **kwargs), status="Infeasible_Problem_Detected")

    monkeypatch.setattr(start, "solve_mesh", infeasible)
    robot, q0, q1 = _case("b")
    res = optimize(robot, q0, q1, law="piecewise-linear")
    assert FELL_BACK in res.message and "Infeasible_Problem_Detected" in res.message
    assert res.options["transcription_start_used"] is False
    off = optimize(
        robot, q0, q1, law="piecewise-linear",
        law_options=PiecewiseLinearOptions(transcription_start=False),
    )  # fmt: skip
    assert res.energy_opt == off.energy_opt  # the same search as without the start


def test_not_tried_where_the_transcription_does_not_model_the_energy() -> None:
    robot, q0, q1 = _case("b")
    shared = EnergyModel(bus="shared")
    res = optimize(robot, q0, q1, law="piecewise-linear", energy_model=shared)
    assert res.options["transcription_start_used"] is False
    with pytest.raises(InvalidInputError, match="transcription_start=True.*paper's energy"):
        optimize(
            robot, q0, q1, law="piecewise-linear", energy_model=shared,
            law_options=PiecewiseLinearOptions(transcription_start=True),
        )  # fmt: skip
    with pytest.raises(InvalidInputError, match="transcription_start"):
        PiecewiseLinearOptions(transcription_start="yes")  # type: ignore[arg-type]
    assert ts.unsupported(ptpopt.build_problem(robot, q0, q1), shared) is not None


def test_it_leaves_the_double_trapezoids_basin_on_a_panda_move() -> None:
    """Measured: 12.48 J from the double trapezoid's optimum, 8.63 J from this start
    (bound (a) 7.98 J on the unrounded move): the start must land below 10 J."""
    robot = ptpopt.load_robot("panda")
    res = optimize(robot, PANDA_Q0, PANDA_Q1, law="piecewise-linear")
    assert res.options["transcription_start_used"] is True, res.message
    assert res.success, res.message
    assert res.energy_opt < 10.0


def test_the_start_keeps_position_limits_between_mesh_nodes() -> None:
    """panda_joint6 ends 3 mrad from its upper limit: between nodes the quadratic q of the
    transcription overshot it by 2.5 mrad before the limits were imposed at its Gauss points."""

    # measured without friction; with the Panda's Gaz friction this start overshoots by
    # 0.8 mrad between Gauss points (a start: the search's exact checks then hold the limit)
    robot = ptpopt.load_robot("panda", friction=False)
    q0 = [-2.8, -1.70, 0.3, -0.08, -1.2, 3.70, -1.5]
    q1 = [-1.2, 1.70, 0.4, -1.8, 0.04, 0.05, -0.78]
    res = optimize(robot, q0, q1, collision=False)  # the double-trapezoid optimum
    problem = ptpopt.build_problem(robot, q0, q1)
    joints = tuple(sorted(problem.free))
    T, Ta = problem.duration, problem.accel_time
    tk = knot_times(T, Ta, DEFAULT_KNOTS)
    W, note = ts.transcription_start(problem, joints, tk, tk, res.optimal)
    assert W is not None, note
    q, _, _ = trajectory_from_knots(problem, joints, tk, W).at_time(np.linspace(0, T, 20001))
    excess = max(float(np.max(q - robot.upper)), float(np.max(robot.lower - q)))
    assert excess < 2e-4  # [rad]; measured 2e-5 now, 2.5e-3 without the Gauss-point limits


@pytest.mark.parametrize(("flag", "used"), [("off", False), ("on", True), ("auto", True)])
def test_cli_switch(tmp_path, flag: str, used: bool) -> None:
    import json

    from ..cli_run import MOVE
    from ..cli_run import ptpopt as run

    out = tmp_path / "r.json"
    p = run(
        "optimize", "planar_2r", *MOVE, "--law", "piecewise-linear",
        "--transcription-start", flag, "--json", str(out),
    )  # fmt: skip
    assert p.returncode == 0, p.stderr
    opts = json.loads(out.read_text())["options"]
    assert opts["transcription_start_used"] is used
    bad = run("optimize", "planar_2r", *MOVE, "--transcription-start", "off")
    assert bad.returncode == 2
    assert "--transcription-start needs --law piecewise-linear" in bad.stderr
