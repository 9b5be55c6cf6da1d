"""Tests written for planted defects of ``dev/contract/mutants.py`` that the suite let through.

Each test names, in its docstring, the defect it was written to catch; the
expected values are worked out here (dense sampling, the drive constants
written out, the rule as the documentation states it), not read from the
code under test.
"""

from __future__ import annotations

from concurrent.futures import Executor
from pathlib import Path

import numpy as np
import pytest

import ptpopt
from ptpopt import Trajectory
from ptpopt.collision import CollisionChecker, clearance_issue
from ptpopt.exceptions import InvalidInputError
from ptpopt.laws import DoubleTrapezoid, SumLaw, Trapezoid
from ptpopt.laws.lobe import lobe
from ptpopt.program import optimize_program

from ..independent import drive_constants

OPTS = {"collision": False}

# --- drive precedence: [defaults] fills, never overrides -----------------------------


def test_sidecar_defaults_never_override_a_joints_own_values(tmp_path: Path) -> None:
    """Catches: ``[defaults]`` (or ``default_drive=``) overriding a joint's own values.

    Every field of ``[defaults]`` is also set by a joint's own table (joint
    2), by the URDF's ``<ptpopt:drive>`` (joint 1's resistance) or by its
    ``<mechanicalReduction>`` (joint 1's gear ratio 120). The rule
    (``ptpopt.model.drives``): a joint's own table and ``<ptpopt:drive>`` beat
    ``[defaults]``; ``[defaults]`` (typed by the user) beats
    ``<mechanicalReduction>`` (a value many URDFs leave at a placeholder)."""
    side = tmp_path / "drives.toml"
    side.write_text(
        "[defaults]\nefficiency = 0.7\ngear_ratio = 50.0\nresistance = 9.0\npeak_torque = 2.5\n"
        "[drives.joint2]\nefficiency = 0.85\ngear_ratio = 101.25\nresistance = 2.2\n"
    )
    robot = ptpopt.load_robot("planar_2r", drives=side)
    d1, d2 = robot.drives["joint1"], robot.drives["joint2"]
    # the joint's own table wins over [defaults]
    assert (d2.efficiency, d2.gear_ratio, d2.resistance) == (0.85, 101.25, 2.2)
    # the URDF's <ptpopt:drive> wins over [defaults]
    assert (d1.efficiency, d1.resistance) == (1.0, 1.5)
    # [defaults] wins over <mechanicalReduction>, and says what it replaced
    assert d1.gear_ratio == 50.0
    assert "over URDF <transmission> mechanicalReduction = 120" in d1.source("gear_ratio")
    # [defaults] fills what nobody gives
    assert d1.peak_torque == 2.5 and d2.peak_torque == 2.5
    # default_drive= likewise: never over a joint's own table
    again = ptpopt.load_robot("planar_2r", drives=side, default_drive={"gear_ratio": 7.0})
    assert again.drives["joint2"].gear_ratio == 101.25
    assert again.drives["joint1"].gear_ratio == 7.0


# --- the collision check's margin ----------------------------------------------------


def test_a_ready_checkers_own_larger_margin_is_kept() -> None:
    """Catches: a ready :class:`CollisionChecker`'s own margin ignored by the
    candidate check (only ``min_clearance`` checked)."""
    robot = ptpopt.load_robot("planar_2r")
    T = 0.9
    traj = Trajectory(
        robot.joint_names, (Trapezoid(-0.5, 1.5, T, T / 3), Trapezoid(0.8, -0.6, T, T / 3))
    )
    d = CollisionChecker(robot).check_trajectory(traj).min_distance
    assert 0.02 < d < 1.0, d  # the premise: clear, by a margin we can exceed
    strict = CollisionChecker(robot, margin=d + 0.01)
    issue, dist = clearance_issue(strict, traj, 0.0)
    assert issue != "" and dist == pytest.approx(d, abs=1e-6)
    # and the larger of the two wins the other way round too
    issue, _ = clearance_issue(CollisionChecker(robot), traj, d + 0.01)
    assert issue != ""
    issue, _ = clearance_issue(CollisionChecker(robot, margin=d / 2), traj, 0.0)
    assert issue == ""


# --- the gripper rule ----------------------------------------------------------------

LINK = (
    '<link name="{}"><inertial><mass value="1"/>'
    '<inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>'
)
JOINT = (
    '<joint name="{}" type="revolute"><parent link="{}"/><child link="{}"/>'
    '<origin xyz="0 0 0.1"/><axis xyz="0 0 1"/>'
    '<limit lower="-1" upper="1" effort="10" velocity="1"/></joint>'
)
RIGID = dict(
    gear_ratio=100, rotor_inertia=0.0, torque_constant=0.1, resistance=1.0, motor_speed_limit=300.0
)


def _chain_urdf(tmp_path: Path, names: list[str]) -> Path:
    links = ["base"] + [f"l{k}" for k in range(len(names))]
    body = "".join(LINK.format(x) for x in links[1:]) + '<link name="base"/>'
    body += "".join(JOINT.format(n, a, b) for n, a, b in zip(names, links[:-1], links[1:]))
    path = tmp_path / "arm.urdf"
    path.write_text(f'<robot name="arm">{body}</robot>')
    return path


def test_gripper_rule_locks_only_trailing_joints(tmp_path: Path) -> None:
    """Catches: gripper-like joints locked anywhere along the chain, not only at its end.

    ``hand_roll`` reads like a gripper joint but an arm joint follows it."""
    urdf = _chain_urdf(tmp_path, ["shoulder", "hand_roll", "wrist"])
    robot = ptpopt.load_robot(urdf, default_drive=RIGID)
    assert robot.joint_names == ("shoulder", "hand_roll", "wrist")
    assert not robot.gripper_locked
    # the premise: at the end of the chain the same name is locked
    urdf = _chain_urdf(tmp_path, ["shoulder", "wrist", "hand_roll"])
    robot = ptpopt.load_robot(urdf, default_drive=RIGID)
    assert robot.joint_names == ("shoulder", "wrist") and robot.gripper_locked == ("hand_roll",)


# --- the clearance certificate's speed bound -----------------------------------------


def test_speed_bound_covers_the_peaks_between_samples() -> None:
    """Catches: the speed bound between two samples taken from the samples only,
    without the laws' breakpoint speeds (a lobe's peak lies between samples)."""
    robot = ptpopt.load_robot("planar_2r")
    checker = CollisionChecker(robot)
    T = 0.9
    traj = Trajectory(
        robot.joint_names,
        (
            Trapezoid(-0.5, 1.5, T, T / 2),  # a triangle: its peak at 0.45 s
            SumLaw(Trapezoid(0.8, 0.0, T, 0.21), DoubleTrapezoid(T, 0.37, -2.0, 1 / 2)),
        ),
    )
    t = traj.sample(0.2)  # coarse: the breakpoints fall between samples
    _, v, _ = traj.at_time(t)
    bound = checker._speed_bound(traj, t, v)
    peak = np.zeros_like(bound)
    for k in range(len(t) - 1):
        _, vk, _ = traj.at_time(np.linspace(t[k], t[k + 1], 2001))
        peak[k] = np.abs(vk).max(axis=0)
    assert np.all(bound >= peak * (1 - 1e-12))
    # the premise: the samples alone would miss a peak
    ends = np.maximum(np.abs(v[:-1]), np.abs(v[1:]))
    assert np.any(peak > ends * 1.05)


# --- a lobe at its breakpoints -------------------------------------------------------


@pytest.mark.parametrize("ratio", [0.25, 0.5])
def test_lobe_acceleration_at_a_breakpoint_is_the_following_phases(ratio: float) -> None:
    """Catches: the documented "acceleration of the following phase at a
    breakpoint" broken at the lobe's exact start, ends of its ramps or end."""
    start, length, height = 0.25, 0.5, 2.0
    r = ratio * length
    slope = height / r
    t = np.array([start, start + r, start + length - r, start + length])
    _, _, a = lobe(t, start, length, ratio, height)
    # start: rising; end of the rise: cruising (none at ratio 1/2: the fall begins);
    # start of the fall: falling; the end: at rest
    expect = [slope, 0.0, -slope, 0.0] if ratio < 0.5 else [slope, -slope, -slope, 0.0]
    np.testing.assert_array_equal(a, expect)
    # just before each breakpoint, the phase that ends there
    eps = 1e-9
    _, _, before = lobe(t - eps, start, length, ratio, height)
    np.testing.assert_array_equal(before, [0.0, slope, 0.0 if ratio < 0.5 else slope, -slope])


# --- programs: where the cell waits, and the dwells in the minimum cycle time --------

LOW, HIGH = [np.pi / 2, 0.0], [0.0, 0.0]
"""planar_2r upright (gravity on no lever) and stretched out horizontally."""


def _holding(robot, q) -> float:
    """``sum_j Ra_j i_j^2`` at rest, the drive constants written out."""
    c_i, ra, _ = drive_constants(robot)
    zero = np.zeros((1, robot.n_joints))
    i = robot.inverse_dynamics(np.atleast_2d(q), zero, zero)[0] * c_i
    return float((ra * i * i).sum())


class NoExecutor(Executor):
    def submit(self, fn, /, *args, **kwargs):  # type: ignore[no-untyped-def]
        raise AssertionError("nothing may run before the program is validated")


def test_the_cell_waits_where_holding_costs_least() -> None:
    """Catches: the slack's waiting placed at the waypoint with the highest holding power."""
    robot = ptpopt.load_robot("planar_2r")
    hold = [_holding(robot, LOW), _holding(robot, HIGH)]
    assert hold[1] > 10 * hold[0] + 1e-2  # the premise: the waypoints differ
    for order, cheap in (([HIGH, LOW], 1), ([LOW, HIGH], 0)):
        # the move's duration is fixed: the whole slack is waited out
        res = optimize_program(
            robot, order, executor="inline", duration=1.0, cycle_time=3.0, **OPTS
        )
        assert res.wait == (cheap, pytest.approx(2.0)), (order, res.wait)
        assert res.summary["energy_hold"] == pytest.approx(2.0 * hold[0], rel=1e-9, abs=1e-12)


def test_the_minimum_cycle_time_counts_the_dwells() -> None:
    """Catches: the program's minimum cycle time computed without its dwells
    (a ``cycle_time`` below moves + dwells accepted)."""
    robot = ptpopt.load_robot("planar_2r")
    W = [[0.2, 0.5], [1.0, 1.2]]
    probe = optimize_program(robot, W, executor="inline", **OPTS)
    moves = float(probe.summary["min_cycle_time"])
    assert probe.summary["min_cycle_time"] == pytest.approx(sum(probe.durations))
    with pytest.raises(InvalidInputError, match="below the program's minimum"):
        optimize_program(robot, W, executor=NoExecutor(), dwell=0.5, cycle_time=moves + 0.5,
                         **OPTS)  # fmt: skip
