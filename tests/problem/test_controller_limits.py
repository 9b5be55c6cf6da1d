"""The limits a real controller enforces: acceleration, jerk (reported), joint effort.

Each test is built from the failing case: before these limits were read,
the README's UR5 move with a 4 rad/s^2 limit gave a double-trapezoid
optimum peaking at 17.8 rad/s^2 (its reference at 16.5), and a 1.05x
effort limit on the UR5's shoulder lift an optimum at 87.7 N m against
60.1 N m.
"""

from __future__ import annotations

import dataclasses
import json
import math
import re
import warnings

import numpy as np
import pytest

import ptpopt
from ptpopt.exceptions import InvalidInputError, JerkLimitWarning, UnknownJointError
from ptpopt.model.library import arm_spec
from ptpopt.model.robot import with_acceleration_limits
from ptpopt.optimize.piecewise_linear import PiecewiseLinearOptions
from ptpopt.problem import (
    MIN_ACCEL_FRACTION,
    build_problem,
    peak_acceleration,
    peak_acceleration_step,
)
from ptpopt.problem.constraints import limit_values
from tests.cli_run import ptpopt as run_cli

UR5_MOVE = ([0, -1.57, 1.57, -1.57, -1.57, 0], [1.2, -1.05, 1.22, -1.75, -1.57, 0.52])
"""The README's UR5 move."""

R2_MOVE = ([-0.68, 1.91], [1.07, 1.32])
"""A 2R move of the README."""

ARTOL = 1e-9
"""Relative slack of an acceleration check (the limits keep a 1e-10 margin)."""


def write(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(text)
    return path


def sampled_accel(traj, dt=1e-4):
    """max |qddot| per joint on a fine grid (independent of the exact peak)."""
    t = traj.sample(dt)
    return np.abs(traj.at_time(t)[2]).max(axis=0)


# ------------------------------------------------------------ 1. reading them

LIMITS = """
joint_limits:
  joint1:
    has_acceleration_limits: true
    max_acceleration: 6.0
    has_deceleration_limits: true
    max_deceleration: 5.0
  joint2:
    has_acceleration_limits: false
    max_acceleration: 0
"""


def test_joint_limits_file_sets_the_acceleration_limit(tmp_path) -> None:
    robot = ptpopt.load_robot("planar_2r", joint_limits=write(tmp_path, "l.yaml", LIMITS))
    assert robot.acceleration_limit is not None
    assert robot.acceleration_limit[0] == 5.0  # the deceleration limit is stricter
    assert math.isinf(robot.acceleration_limit[1])  # has_acceleration_limits: false
    # the library's limit and the file's: the stricter wins, per joint
    both = ptpopt.load_robot(
        "planar_2r", joint_limits=write(tmp_path, "l.yaml", LIMITS), acceleration_limits=[7, 3]
    )
    assert list(both.acceleration_limit) == [5.0, 3.0]
    # a worker reloads the same limits
    again = ptpopt.load_robot("planar_2r", **both.load_options)
    assert list(again.acceleration_limit) == [5.0, 3.0]


def test_library_acceleration_limits_forms() -> None:
    base = ptpopt.load_robot("planar_2r")
    assert base.acceleration_limit is None
    assert list(with_acceleration_limits(base, 4.0).acceleration_limit) == [4.0, 4.0]
    by_name = with_acceleration_limits(base, {"joint2": 2.5})
    assert math.isinf(by_name.acceleration_limit[0]) and by_name.acceleration_limit[1] == 2.5
    # inf / nan mean "none": no limit at all is the paper's robot again
    assert with_acceleration_limits(base, [math.inf, math.nan]).acceleration_limit is None


@pytest.mark.parametrize(
    ("value", "error", "match"),
    [
        (0.0, InvalidInputError, "> 0"),
        (-1.0, InvalidInputError, "> 0"),
        ([1.0], InvalidInputError, "2 values"),
        ({"elbow": 1.0}, UnknownJointError, "elbow"),
        ("fast", InvalidInputError, "must be a number"),
    ],
)
def test_bad_acceleration_limits(value, error, match) -> None:
    with pytest.raises(error, match=match):
        ptpopt.load_robot("planar_2r", acceleration_limits=value)


def test_bad_acceleration_entry_in_the_file(tmp_path) -> None:
    text = "joint_limits:\n  joint1:\n    has_acceleration_limits: true\n    max_acceleration: 0\n"
    with pytest.raises(InvalidInputError, match="max_acceleration must be a finite number > 0"):
        ptpopt.load_robot("planar_2r", joint_limits=write(tmp_path, "l.yaml", text))


# ------------------------------------------------------- 1. the reference


def test_without_acceleration_limits_the_reference_is_the_papers() -> None:
    robot = ptpopt.load_robot("ur5")
    p = build_problem(robot, *UR5_MOVE)
    assert p.accel_time == pytest.approx(p.duration / 3, rel=1e-15)


@pytest.mark.parametrize("amax", [0.5, 4.0, 30.0])
def test_reference_is_the_time_optimal_synchronised_trapezoid(amax) -> None:
    robot = ptpopt.load_robot("ur5", acceleration_limits=amax)
    p = build_problem(robot, *UR5_MOVE)
    ref, T, Ta = p.reference, p.duration, p.accel_time
    D = np.abs(np.subtract(*UR5_MOVE[::-1]))
    C, P = (D / robot.velocity_limit).max(), (D / amax).max()
    # the shortest T with one Ta for every joint: C + P / C, or a triangle 2 sqrt(P)
    expected = C + P / C if C * C >= P else 2 * math.sqrt(P)
    assert pytest.approx(expected, rel=1e-12) == T
    assert Ta == pytest.approx(min(P / C, T / 2) if C * C >= P else T / 2, rel=1e-12)
    a, v = peak_acceleration(ref), ref.peak_speed()
    assert np.all(a <= robot.acceleration_limit) and np.all(v <= robot.velocity_limit)
    assert sampled_accel(ref).max() <= amax
    # time-optimal: some joint is at one of its limits
    at_limit = np.isclose(a, amax, rtol=1e-9) | np.isclose(v, robot.velocity_limit, rtol=1e-9)
    assert at_limit[list(p.bottleneck)].all() and p.bottleneck


def test_huge_limit_stops_at_the_smallest_accel_fraction() -> None:
    robot = ptpopt.load_robot("ur5", acceleration_limits=1e4)
    p = build_problem(robot, *UR5_MOVE)
    assert p.accel_time / p.duration == pytest.approx(MIN_ACCEL_FRACTION, rel=1e-12)
    assert p.violations(p.reference) == []


def test_joint_without_a_limit_keeps_the_papers_shape() -> None:
    # elbow alone limited, and loosely: the others are not given infinite accelerations
    robot = ptpopt.load_robot("ur5", acceleration_limits={"elbow_joint": 1e6})
    p = build_problem(robot, *UR5_MOVE)
    plain = build_problem(ptpopt.load_robot("ur5"), *UR5_MOVE)
    assert p.duration == pytest.approx(plain.duration, rel=1e-12)
    assert p.accel_time == pytest.approx(plain.accel_time, rel=1e-12)


@pytest.mark.parametrize("option", [{"accel_fraction": 0.1}, {"accel_time": 0.05}])
def test_a_given_shape_is_slowed_down_to_the_limit(option) -> None:
    robot = ptpopt.load_robot("ur5", acceleration_limits=4.0)
    p = build_problem(robot, *UR5_MOVE, **option)
    if "accel_fraction" in option:
        assert p.accel_time / p.duration == pytest.approx(0.1, rel=1e-12)
    else:
        assert p.accel_time == 0.05
    a = peak_acceleration(p.reference)
    assert a.max() <= 4.0 and a.max() == pytest.approx(4.0, rel=1e-9)


def test_stretched_duration_keeps_the_limits() -> None:
    robot = ptpopt.load_robot("ur5", acceleration_limits=4.0)
    T = build_problem(robot, *UR5_MOVE).duration
    p = build_problem(robot, *UR5_MOVE, duration=1.5 * T)
    assert p.duration == 1.5 * T and len(p.free) == 5
    assert peak_acceleration(p.reference).max() <= 4.0 / 2.25 * (1 + 1e-12)


# ------------------------------------------------------------ 1. the laws


@pytest.fixture(scope="module")
def ur5_accel4():
    robot = ptpopt.load_robot("ur5", acceleration_limits=4.0)
    return robot, ptpopt.optimize(robot, *UR5_MOVE)


def test_double_trapezoid_keeps_the_acceleration_limit(ur5_accel4) -> None:
    robot, res = ur5_accel4
    assert res.success and res.status == 0 and res.saving > 0
    assert "scaled" not in res.message, res.message  # the search saw the limit itself
    peak = peak_acceleration(res.optimal)
    assert np.all(peak <= robot.acceleration_limit), peak  # was 17.8 rad/s^2
    assert sampled_accel(res.optimal).max() <= 4.0
    assert res.peak_accel().max() == peak.max()
    assert res.duration == build_problem(robot, *UR5_MOVE).duration
    q0, _, _ = res.optimal.at_time(0.0)
    q1, v1, _ = res.optimal.at_time(res.duration)
    assert np.allclose(q0, UR5_MOVE[0], atol=1e-12) and np.allclose(q1, UR5_MOVE[1], atol=1e-12)
    assert np.all(v1 == 0)


def test_h1_bounds_are_the_exact_acceleration_bounds() -> None:
    # a free joint whose box the acceleration limit narrows: at the bound the
    # summed law reaches the limit exactly, a little beyond it exceeds it
    robot = ptpopt.load_robot("ur5", acceleration_limits=4.0)
    p = build_problem(robot, *UR5_MOVE)
    # the same problem without the acceleration limit: speed and position bounds only
    p0 = dataclasses.replace(p, robot=dataclasses.replace(robot, acceleration_limit=None))
    checked = 0
    for k in p.free:
        for alpha in np.linspace(0.05, 0.95, 7) * p.duration:
            lb, ub = p.h1_bounds(k, alpha)
            lb0, ub0 = p0.h1_bounds(k, alpha)
            for h, h0 in ((ub, ub0), (lb, lb0)):
                if h == h0 or h == 0:
                    continue  # the speed or position limit binds, not the acceleration
                f = p.free.index(k)
                a_at = peak_acceleration(p.trajectory(*_params(p, f, alpha, h)))[k]
                a_out = peak_acceleration(p.trajectory(*_params(p, f, alpha, h * 1.001)))[k]
                assert a_at <= 4.0 and a_at == pytest.approx(4.0, rel=1e-9)
                assert a_out > 4.0
                checked += 1
    assert checked > 0


def _params(p, f, alpha, h):
    alphas = np.full(len(p.free), 0.5 * p.duration)
    h1 = np.zeros(len(p.free))
    alphas[f], h1[f] = alpha, h
    return alphas, h1


def test_violations_name_the_joint_the_acceleration_and_the_limit() -> None:
    robot = ptpopt.load_robot("planar_2r", acceleration_limits=5.0)
    p = build_problem(robot, *R2_MOVE)
    fast = build_problem(ptpopt.load_robot("planar_2r"), *R2_MOVE).reference  # Ta = T/3
    issues = p.violations(fast)
    peak = peak_acceleration(fast)
    assert any(
        f"joint1: acceleration {peak[0]:.9g} rad/s^2 > limit 5 rad/s^2" in i for i in issues
    ), issues
    assert p.violations(p.reference) == []


@pytest.mark.parametrize("search", ["thorough", "fast"])
def test_piecewise_linear_keeps_the_acceleration_limit(search) -> None:
    robot = ptpopt.load_robot("planar_2r", acceleration_limits=[6.0, 3.0])
    res = ptpopt.optimize(
        robot, *R2_MOVE, law="piecewise-linear", law_options=PiecewiseLinearOptions(search=search)
    )
    assert res.success and res.saving > 0, res.message
    assert "of the way" not in res.message, res.message  # not scaled back: the search saw it
    # below the double trapezoid's optimum (0.90 % against 0.59 %): without the
    # limit in its constraints the search's candidates fail and the planner's is kept
    assert res.saving > 1.2 * ptpopt.optimize(robot, *R2_MOVE).saving
    assert np.all(peak_acceleration(res.optimal) <= robot.acceleration_limit)
    assert np.all(sampled_accel(res.optimal) <= robot.acceleration_limit)
    if search == "fast":  # the transcription has no acceleration limits: it hands over
        assert "no acceleration limits" in res.message and "searched thoroughly" in res.message
        assert res.options["fast_search_used"] is False


def test_several_free_joints_keep_the_limit_in_the_active_set_polish() -> None:
    robot = ptpopt.load_robot("ur5", acceleration_limits=[4.0, 4.0, 1.5, 1.0, 4.0, 1.2])
    res = ptpopt.optimize(robot, *UR5_MOVE, collision=False)
    assert res.success and len(res.free) > 1
    assert "scaled" not in res.message, res.message
    # the first-order certificate explains the gradient by the acceleration
    # constraints it binds on (0.52 without them in the active set)
    assert res.certificate is not None and res.certificate["kkt_residual"] < 1e-3
    assert np.all(peak_acceleration(res.optimal) <= robot.acceleration_limit)


# ------------------------------------------------------------------ 2. jerk


JERK = """
joint_limits:
  joint1:
    has_jerk_limits: true
    max_jerk: 100
  joint2:
    max_jerk: 50
"""


def test_jerk_limits_warn_once_and_steps_are_reported(tmp_path) -> None:
    path = write(tmp_path, "jerk.yaml", JERK)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        robot = ptpopt.load_robot("planar_2r", joint_limits=path)
    jerk = [w for w in caught if issubclass(w.category, JerkLimitWarning)]
    assert len(jerk) == 1 and "joint1, joint2" in str(jerk[0].message)
    assert "piecewise constant" in str(jerk[0].message)
    assert robot.jerk_limited == ("joint1", "joint2")
    res = ptpopt.optimize(robot, *R2_MOVE)
    d = res.to_dict()
    step_ref = peak_acceleration_step(res.reference)
    # the reference jumps from rest to its peak acceleration at t = 0
    assert np.allclose(step_ref, peak_acceleration(res.reference), rtol=1e-12)
    assert d["peak_accel_step_ref"] == dict(zip(robot.joint_names, step_ref.tolist()))
    assert d["peak_accel_step_opt"]["joint2"] == res.peak_accel_step()[1] > 0
    assert d["jerk_limited"] == ["joint1", "joint2"]
    assert "largest step" in res.summary() and "jerk limits of joint1, joint2" in res.summary()


def test_acceleration_step_of_an_optimum_against_samples(ur5_accel4) -> None:
    _, res = ur5_accel4
    t = res.optimal.sample(1e-5)
    a = res.optimal.at_time(t)[2]
    sampled = np.abs(np.diff(a, axis=0)).max(axis=0)
    sampled = np.maximum(sampled, np.abs(a[0]))  # from rest at t = 0
    assert np.all(sampled <= res.peak_accel_step() * (1 + 1e-12))
    assert np.allclose(sampled, res.peak_accel_step(), rtol=1e-9, atol=1e-9)


def test_no_accel_line_without_limits() -> None:
    res = ptpopt.optimize(ptpopt.load_robot("planar_2r"), *R2_MOVE)
    assert "peak acceleration" not in res.summary()
    assert res.acceleration_limit is None and res.jerk_limited == ()


# ---------------------------------------------------------------- 3. effort


def ur5_with_effort(tmp_path, joint, effort):
    """The bundled UR5 with one joint's ``<limit effort>`` changed."""
    spec = arm_spec("ur5")
    text = spec.urdf.read_text()
    pattern = rf'(name="{joint}" type="revolute">.*?<limit effort=")[^"]*(")'
    text, n = re.subn(pattern, rf"\g<1>{float(effort)!r}\g<2>", text, count=1, flags=re.S)
    assert n == 1
    path = tmp_path / "ur5_effort.urdf"
    path.write_text(text)
    return ptpopt.load_robot(path, drives=spec.sidecar, effort_limits=True)


def peak_joint_torque(robot, traj, dt=1e-4):
    """max |tau| per joint on a fine grid and on both sides of every breakpoint."""
    tb = traj.breakpoints
    t = np.clip(np.concatenate([traj.sample(dt), tb - 1e-12, tb + 1e-12]), 0, traj.duration)
    return np.abs(robot.inverse_dynamics(*traj.at_time(t))).max(axis=0)


@pytest.fixture(scope="module")
def ur5_plain():
    robot = ptpopt.load_robot("ur5")
    return robot, ptpopt.optimize(robot, *UR5_MOVE, collision=False)


def test_reference_over_the_effort_is_refused(tmp_path, ur5_plain) -> None:
    base, plain = ur5_plain
    k = base.joint_index("shoulder_lift_joint")
    peak = peak_joint_torque(base, plain.reference)[k]
    robot = ur5_with_effort(tmp_path, "shoulder_lift_joint", 0.9 * peak)
    res = ptpopt.optimize(robot, *UR5_MOVE, collision=False)
    assert not res.success and res.status == 3
    assert res.optimal is res.reference
    msg = res.message
    assert "shoulder_lift_joint: peak joint torque" in msg and "effort limit" in msg, msg
    assert f"{0.9 * peak:.6g} N m" in msg, msg
    reported = float(re.search(r"peak joint torque ([\d.]+) N m", msg).group(1))
    assert reported == pytest.approx(peak, rel=1e-5)


def test_optimum_keeps_the_effort_limit(tmp_path, ur5_plain) -> None:
    base, plain = ur5_plain
    k = base.joint_index("shoulder_lift_joint")
    ref_peak = peak_joint_torque(base, plain.reference)[k]
    assert peak_joint_torque(base, plain.optimal)[k] > 1.3 * ref_peak  # 87.7 against 57.2
    effort = 1.05 * ref_peak
    robot = ur5_with_effort(tmp_path, "shoulder_lift_joint", effort)
    assert robot.effort_limit[k] == effort
    res = ptpopt.optimize(robot, *UR5_MOVE, collision=False)
    assert res.success and res.saving > 0, res.message
    assert peak_joint_torque(robot, res.optimal)[k] <= effort * (1 + 1e-6)


def test_fast_search_keeps_the_effort_limit(tmp_path, ur5_plain) -> None:
    # the NLP reads the drives' limits: an optimum over the effort makes the
    # fast search impose it as one (else it would hand over)
    base, plain = ur5_plain
    k = base.joint_index("shoulder_lift_joint")
    effort = 1.05 * peak_joint_torque(base, plain.reference)[k]
    robot = ur5_with_effort(tmp_path, "shoulder_lift_joint", effort)
    res = ptpopt.optimize(
        robot, *UR5_MOVE, collision=False, law="piecewise-linear",
        law_options=PiecewiseLinearOptions(search="fast"),
    )  # fmt: skip
    assert res.success and res.saving > 0, res.message
    assert res.options["fast_search_used"] is True, res.message
    assert peak_joint_torque(robot, res.optimal)[k] <= effort * (1 + 1e-6)


def test_effort_limits_are_enforced_by_default(tmp_path, ur5_plain) -> None:
    # enforced by default (a URDF's effort is a limit the user gave); effort_limits=False
    # (--no-effort-limits) reads and ignores it, for URDFs whose efforts are placeholders
    base, plain = ur5_plain
    k = base.joint_index("shoulder_lift_joint")
    effort = 0.9 * peak_joint_torque(base, plain.reference)[k]
    spec = arm_spec("ur5")
    path = ur5_with_effort(tmp_path, "shoulder_lift_joint", effort).source
    robot = ptpopt.load_robot(path, drives=spec.sidecar, effort_limits=False)
    assert robot.effort_limit is None and robot.urdf_effort[k] == effort
    assert robot.load_options["effort_limits"] is False  # a worker ignores them too
    res = ptpopt.optimize(robot, *UR5_MOVE, collision=False)
    assert res.success and res.energy_opt == plain.energy_opt
    enforced = ptpopt.load_robot(path, drives=spec.sidecar)
    assert enforced.load_options["effort_limits"] is True  # a worker enforces them too
    assert ptpopt.optimize(enforced, *UR5_MOVE, collision=False).status == 3
    move = ["--start", ",".join(map(str, UR5_MOVE[0])), "--goal", ",".join(map(str, UR5_MOVE[1]))]
    cli = ["optimize", str(path), "--drives", str(spec.sidecar), "--no-collision", *move]
    assert run_cli(*cli, "--no-effort-limits").returncode == 0
    out = run_cli(*cli)
    assert out.returncode == 1 and "shoulder_lift_joint: peak joint torque" in out.stderr


def test_zero_effort_means_not_given(tmp_path, ur5_plain) -> None:
    base, plain = ur5_plain
    robot = ur5_with_effort(tmp_path, "elbow_joint", 0)
    k = robot.joint_index("elbow_joint")
    assert math.isinf(robot.effort_limit[k]) and math.isinf(robot.urdf_effort[k])
    assert limit_values(robot, "peak_torque")[k] == robot.drives["elbow_joint"].peak_torque
    res = ptpopt.optimize(robot, *UR5_MOVE, collision=False)
    assert res.energy_opt == plain.energy_opt  # the zero is no limit at all
    out = run_cli("info", str(robot.source), "--drives", str(arm_spec("ur5").sidecar))
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    line = next(x for x in lines if x.strip().startswith("elbow_joint ") and "effort" in x)
    assert "not given" in line, line


def test_effort_equal_to_the_drive_limit_changes_nothing() -> None:
    # the bundled UR5's URDF effort is its drive file's peak torque (rounded):
    # the drive's value is kept to the bit
    robot = ptpopt.load_robot("ur5", effort_limits=True)
    drive = [robot.drives[n].peak_torque for n in robot.joint_names]
    assert list(limit_values(robot, "peak_torque")) == drive


# ------------------------------------------------------------------- CLI


def test_cli_max_accel(tmp_path) -> None:
    out = run_cli(
        "optimize", "planar_2r", "--start", "-0.68,1.91", "--goal", "1.07,1.32",
        "--max-accel", "joint1=6,joint2=3", "--json", str(tmp_path / "r.json"),
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    d = json.loads((tmp_path / "r.json").read_text())
    assert d["acceleration_limit"] == {"joint1": 6.0, "joint2": 3.0}
    assert d["peak_accel_opt"]["joint1"] <= 6.0 and d["peak_accel_opt"]["joint2"] <= 3.0
    assert "peak acceleration [rad/s^2]" in out.stdout


@pytest.mark.parametrize("value", ["fast", "joint1=", "elbow=3", "joint1=-2", "4,5"])
def test_cli_bad_max_accel_is_one_line_and_exit_2(value) -> None:
    out = run_cli("optimize", "planar_2r", "--start", "-0.68,1.91", "--goal", "1.07,1.32",
                  "--max-accel", value)  # fmt: skip
    assert out.returncode == 2, out.stderr
    assert out.stderr.count("\n") == 1 and out.stderr.startswith("ptpopt: error:"), out.stderr


def test_cli_jerk_warning_once(tmp_path) -> None:
    path = write(tmp_path, "jerk.yaml", JERK)
    out = run_cli("optimize", "planar_2r", "--start", "-0.68,1.91", "--goal", "1.07,1.32",
                  "--joint-limits", str(path))  # fmt: skip
    assert out.returncode == 0, out.stderr
    assert out.stderr.count("ptpopt: warning: jerk limits of joint1, joint2") == 1, out.stderr


def test_reference_over_an_acceleration_limit_is_refused() -> None:
    # build_problem keeps the reference within the limits; a problem whose
    # robot has a tighter limit than its reference was built for is refused
    from ptpopt.optimize import DoubleTrapezoidOptions
    from ptpopt.optimize.run import check_reference, prepare

    robot = ptpopt.load_robot("planar_2r", acceleration_limits=5.0)
    run = prepare(robot, *R2_MOVE, collision=False, law_options=DoubleTrapezoidOptions())
    tighter = with_acceleration_limits(robot, {"joint2": 1.0})
    run.problem = dataclasses.replace(run.problem, robot=tighter)
    res = check_reference(run)
    assert res is not None and res.status == 3 and not res.success
    peak = peak_acceleration(run.problem.reference)[1]
    assert f"joint2: acceleration {peak:.9g} rad/s^2 > limit 1 rad/s^2" in res.message
    assert "joint1" not in res.message


def test_moveit2_nested_joint_limits_are_read(tmp_path) -> None:
    # MoveIt 2 config packages write robot_description_planning: joint_limits:
    nested = "robot_description_planning:\n" + "".join(
        "  " + line + "\n" for line in LIMITS.strip().splitlines()
    )
    robot = ptpopt.load_robot("planar_2r", joint_limits=write(tmp_path, "n.yaml", nested))
    assert robot.acceleration_limit[0] == 5.0


def test_a_worker_reloads_the_same_limits() -> None:
    from ptpopt.program.worker import RobotSpec, same_robot

    robot = ptpopt.load_robot("planar_2r", acceleration_limits={"joint2": 3.0})
    assert same_robot(robot, RobotSpec.of(robot).load())
    # limits set by hand, not through load_robot, cannot be reloaded: not the same robot
    by_hand = dataclasses.replace(robot, acceleration_limit=np.array([1.0, 1.0]))
    assert not same_robot(by_hand, RobotSpec.of(by_hand).load())
