"""The piecewise-linear law's fast search (issue 15: the richer law in about a second).

``PiecewiseLinearOptions(search="fast")`` returns the direct transcription's
optimum from the reference after the exact checks, and hands over to the
thorough search where it cannot. These tests check the contract of what it
returns, each hand-over, the clearance it keeps and the switches.
"""

from __future__ import annotations

import importlib
import json

import numpy as np
import pytest

import ptpopt
from ptpopt.energy import EnergyModel, energy
from ptpopt.exceptions import InvalidInputError
from ptpopt.optimize import PiecewiseLinearOptions, optimize
from ptpopt.paper import TABLE4, case_robot_and_move

from ..conftest import require
from ..problem.test_limits import BALL, CLEARANCE, assert_keeps_the_clearance

require("casadi")  # the fast search's solver (ptpopt[bound]); fails under CI when missing

FAST = PiecewiseLinearOptions(search="fast")
README_UR5 = ([0, -1.57, 1.57, -1.57, -1.57, 0], [1.2, -1.05, 1.22, -1.75, -1.57, 0.52])
fs = importlib.import_module("ptpopt.optimize.piecewise_linear.fast")


def check_contract(robot: ptpopt.Robot, res: ptpopt.Result, q0, q1) -> None:
    """Speed limits at every breakpoint (the velocity is piecewise linear), T, start, goal."""
    traj = res.optimal
    _, v, _ = traj.at_time(traj.breakpoints)
    assert np.all(np.abs(v) <= robot.velocity_limit)
    q, _, _ = traj.at_time(np.array([0.0, res.duration]))
    np.testing.assert_allclose(q[0], q0, atol=1e-12)
    np.testing.assert_allclose(q[1], q1, atol=1e-12)
    assert res.duration == res.reference.duration == traj.duration
    # the same energy model as the reference's, evaluated again from the trajectory alone
    again = energy(robot, traj).total
    assert abs(again - res.energy_opt) <= 1e-6 * res.energy_ref
    assert res.energy_opt < res.energy_ref


def test_readme_ur5_move() -> None:
    """Measured 15.207 J in 0.5 s; the paper's law 18.19 J, bound (a) 14.99 J (97 %)."""
    robot = ptpopt.load_robot("ur5")
    res = optimize(robot, *README_UR5, law="piecewise-linear", law_options=FAST)
    assert res.status == 0 and res.success, res.message
    assert "fast search" in res.message and "searched thoroughly" not in res.message
    assert res.options["search"] == "fast" and res.options["law"] == "piecewise-linear"
    assert res.options["fast_search_used"] is True
    check_contract(robot, res, *README_UR5)
    assert res.energy_opt < 15.5
    assert res.x.size == len(res.free) * len(res.options["knot_times"])


@pytest.mark.parametrize("label", [c.label for c in TABLE4])
def test_the_contract_on_the_papers_cases(label: str) -> None:
    case = next(c for c in TABLE4 if c.label == label)
    robot, q0, q1 = case_robot_and_move(case)
    res = optimize(robot, q0, q1, law="piecewise-linear", law_options=FAST)
    assert res.options["fast_search_used"] is True, res.message
    assert "searched thoroughly" not in res.message
    check_contract(robot, res, q0, q1)
    paper = optimize(robot, q0, q1)
    # measured 0.14, 4.0, 4.3 and 12.2 % of E_ref lower (cases a-d);
    # 97.2-99.4 % of bound (a)'s saving
    assert res.energy_opt < paper.energy_opt


def test_reshaped_bottleneck() -> None:
    robot = ptpopt.load_robot("ur5")
    opts = PiecewiseLinearOptions(search="fast", reshape_bottleneck=True)
    res = optimize(robot, *README_UR5, law="piecewise-linear", law_options=opts)
    assert res.options["fast_search_used"] is True, res.message
    check_contract(robot, res, *README_UR5)
    assert robot.joint_names[0] in res.free  # shoulder_pan, the bottleneck, carries a law
    free = optimize(robot, *README_UR5, law="piecewise-linear", law_options=FAST)
    assert res.energy_opt < free.energy_opt


def test_hands_over_where_the_energy_model_is_not_the_papers() -> None:
    case = next(c for c in TABLE4 if c.label == "b")
    robot, q0, q1 = case_robot_and_move(case)
    shared = EnergyModel(bus="shared")
    res = optimize(robot, q0, q1, law="piecewise-linear", law_options=FAST, energy_model=shared)
    thorough = optimize(robot, q0, q1, law="piecewise-linear", energy_model=shared)
    assert res.message.endswith(
        "fast search not available (the transcription models the paper's energy only); "
        "searched thoroughly"
    )
    assert res.energy_opt == thorough.energy_opt


def test_hands_over_when_its_optimum_fails_a_check(monkeypatch) -> None:
    """A transcription that broke a speed limit is not returned, not scaled back: searched again."""
    case = next(c for c in TABLE4 if c.label == "b")
    robot, q0, q1 = case_robot_and_move(case)
    thorough = optimize(robot, q0, q1, law="piecewise-linear")
    real = fs.transcribe

    def too_fast(*args, **kwargs):
        out = real(*args, **kwargs)
        return fs.Transcribed(out.W * 50.0, out.note, out.status, out.iterations, 7)

    monkeypatch.setattr(fs, "transcribe", too_fast)
    res = optimize(robot, q0, q1, law="piecewise-linear", law_options=FAST)
    assert "fast search: its optimum failed a check (" in res.message, res.message
    assert "speed" in res.message and res.message.endswith("searched thoroughly")
    assert res.options["fast_search_used"] is False
    check_contract(robot, res, q0, q1)
    assert res.energy_opt == thorough.energy_opt
    assert res.nit > thorough.nit and res.nfev == thorough.nfev + 7  # the fast try counted
    monkeypatch.setattr(fs, "transcribe", lambda *a, **k: fs.Transcribed(None, "IPOPT x"))
    res = optimize(robot, q0, q1, law="piecewise-linear", law_options=FAST)
    assert "fast search: IPOPT x, its point not usable; searched thoroughly" in res.message

    def nothing_added(*args, **kwargs):
        out = real(*args, **kwargs)
        return fs.Transcribed(0.0 * out.W, out.note, out.status, out.iterations)

    monkeypatch.setattr(fs, "transcribe", nothing_added)
    res = optimize(robot, q0, q1, law="piecewise-linear", law_options=FAST)
    assert "fast search: no lower energy than the reference; searched thoroughly" in res.message
    assert res.energy_opt == thorough.energy_opt


def test_reshapes_a_bottleneck_that_moves_alone() -> None:
    """No free joint: the paper's law keeps the reference, the reshaped bottleneck need not."""
    robot = ptpopt.load_robot("planar_2r")
    q0, q1 = [0.0, 0.5], [1.5, 0.5]
    opts = PiecewiseLinearOptions(search="fast", reshape_bottleneck=True)
    res = optimize(robot, q0, q1, law="piecewise-linear", law_options=opts)
    reshaped = PiecewiseLinearOptions(reshape_bottleneck=True)
    thorough = optimize(robot, q0, q1, law="piecewise-linear", law_options=reshaped)
    assert thorough.energy_opt < thorough.energy_ref  # the premise: reshaping pays here
    assert res.options["fast_search_used"] is True, res.message
    check_contract(robot, res, q0, q1)
    assert res.free == (robot.joint_names[0],)


def test_keeps_the_clearance_from_the_ball(monkeypatch) -> None:
    """The transcription dips 2 mm between nodes: the margin grows until the check passes.

    Measured: 16.58 J in 2.1 s (margin 5.98 mm), the thorough search 16.56 J in 10.6 s.
    """
    robot = ptpopt.load_robot("ur5")
    from ..problem.test_limits import UR5_MOVE

    kw = {"obstacles": [BALL], "min_clearance": CLEARANCE, "law": "piecewise-linear"}
    res = optimize(robot, *UR5_MOVE, law_options=FAST, **kw)
    assert "fast search" in res.message and "clearance margin" in res.message, res.message
    assert res.options["fast_search_used"] is True
    assert_keeps_the_clearance(robot, res)
    last = int(res.message.split(" in ")[-1].split()[0])  # the iterations of all tries
    assert last == res.nit
    assert res.energy_opt < 17.0  # the double trapezoid's scaled back: 18.79 J
    # with the margin never grown, the dip fails the check and the thorough search runs
    monkeypatch.setattr(fs, "MAX_MARGIN", 0.0)
    res = optimize(robot, *UR5_MOVE, law_options=FAST, **kw)
    assert "fast search: its optimum failed a check (clearance" in res.message, res.message


def test_lowers_the_drive_limits_where_the_peak_is_between_gauss_points(monkeypatch) -> None:
    """Panda move 23 of dev/bench/bench_arms.py (rounded): 2.4 % over panda_joint2's peak torque
    at 98 % in the NLP; at 93.8 % it passes (measured 6.26 J of 16.09 J, 1.6 s)."""
    robot = ptpopt.load_robot("panda")
    q0 = [-0.4355, -0.3445, 0.2218, -0.8727, -0.467, 1.1531, 0.2713]
    q1 = [-1.7309, -0.2437, -0.6354, -1.7736, -1.5618, 1.9901, 0.4317]
    res = optimize(robot, q0, q1, law="piecewise-linear", law_options=FAST)
    assert res.options["fast_search_used"] is True, res.message
    assert "(drive limits at " in res.message
    check_contract(robot, res, q0, q1)
    assert not ptpopt.problem.constraints.drive_violations(robot, res.breakdown_opt)
    assert res.energy_opt < 0.45 * res.energy_ref
    monkeypatch.setattr(fs, "MAX_TRIES", 1)  # no second transcription: the thorough search
    res = optimize(robot, q0, q1, law="piecewise-linear", law_options=FAST)
    # the URDF's effort (87 N m, enforced by default) is tighter than the drive's 87.03 N m
    assert "fast search: its optimum failed a check (panda_joint2: peak joint torque" in res.message


def test_room_inside_the_position_limits_where_a_peak_left_them(tmp_path) -> None:
    """chain7 move 20 of dev/bench/bench_arms.py (rounded): j6 2.6e-4 rad past its limit between
    the quadrature points; with 0.53 mrad of room it passes (measured 141.1 of 214.9 J)."""
    from ptpopt.model.chains import random_chain_urdf

    path = tmp_path / "chain7.urdf"
    path.write_text(random_chain_urdf(7, seed=7))
    robot = ptpopt.load_robot(path, gravity=True)
    q0 = [-1.2659, 1.6273, -0.0423, -0.6251, -1.2338, 0.3501, -0.3759]
    q1 = [-1.3869, -1.7396, -0.4044, 0.3094, 0.07, 1.4881, 1.5312]
    res = optimize(robot, q0, q1, law="piecewise-linear", law_options=FAST)
    assert res.options["fast_search_used"] is True, res.message
    assert "(position limits " in res.message
    check_contract(robot, res, q0, q1)
    q, _, _ = res.optimal.at_time(np.linspace(0.0, res.duration, 20001))
    assert np.all(q <= robot.upper) and np.all(q >= robot.lower)
    # the room itself: with 2 mrad of it the nodes and Gauss points stay that far inside
    # (measured: j6 peaks there at 3.0992 rad without room, 3.0968 with it; limit 3.1)
    problem = ptpopt.build_problem(robot, q0, q1)
    joints = tuple(sorted(problem.free))
    tk = fs.knot_times(problem.duration, problem.accel_time, 16)
    tn = np.concatenate([[0.0], tk, [problem.duration]])
    h, g = np.diff(tn), 0.5 * (1 + np.array([-1.0, 1.0]) / np.sqrt(3.0))
    points = np.concatenate([tn, (tn[:-1, None] + h[:, None] * g).ravel()])
    peaks = []
    for room in (0.0, 2e-3):
        out = fs.transcribe(
            problem, joints, tk, tk, problem.reference, tol=fs.FAST_TOL,
            speed_scale=fs.SPEED_SCALE, position_room=room,
        )  # fmt: skip
        q, _, _ = fs.trajectory_from_knots(problem, joints, tk, out.W).at_time(points)
        peaks.append(float(q[:, 5].max()))
    assert peaks[0] > robot.upper[5] - 2e-3  # the premise: without room j6 is nearer
    assert peaks[1] <= robot.upper[5] - 2e-3 + 1e-7
    # (without the second transcription the thorough search runs: 34 s, left out here)


def test_reference_invalid_returns_early_with_the_options() -> None:
    robot = ptpopt.load_robot("ur5")
    ball = type(BALL)("ball", "sphere", (0.2,), (0.3, 0.1, 0.4))
    q0, q1 = README_UR5
    res = optimize(robot, q0, q1, law="piecewise-linear", law_options=FAST, obstacles=[ball])
    if res.status != 3:  # the premise: this ball blocks the reference itself
        pytest.fail(f"the ball does not block the reference: {res.message}")
    assert res.options["search"] == "fast" and res.options["fast_search_used"] is False


def test_bad_search_and_cli(tmp_path) -> None:
    with pytest.raises(InvalidInputError, match="search must be one of 'thorough', 'fast'"):
        PiecewiseLinearOptions(search="quick")
    with pytest.raises(InvalidInputError, match="transcription_start=False contradicts it"):
        PiecewiseLinearOptions(search="fast", transcription_start=False)
    from ..cli_run import MOVE
    from ..cli_run import ptpopt as run

    out = tmp_path / "r.json"
    p = run(
        "optimize", "planar_2r", *MOVE, "--law", "piecewise-linear", "--search", "fast",
        "--json", str(out),
    )  # fmt: skip
    assert p.returncode == 0, p.stderr
    rec = json.loads(out.read_text())
    assert rec["options"]["search"] == "fast" and "fast search" in rec["message"]
    bad = run("optimize", "planar_2r", *MOVE, "--search", "fast")
    assert bad.returncode == 2
    assert "--search needs --law piecewise-linear" in bad.stderr
