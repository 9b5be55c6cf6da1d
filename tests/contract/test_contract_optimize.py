"""The optimiser's contract on the paper's cases and on random moves worth testing.

Expected values are derived here (cycle time from the speed limits, energy
from a dense grid of the robot's torques), not read back from the result.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import ptpopt
from ptpopt.paper import TABLE4, case_robot_and_move
from ptpopt.problem import SPEED_MARGIN

from ..independent import dense_energies

DENSE_RTOL = 1e-6
"""Reported energies vs a dense grid (its own error ~1e-8), relative to the energy..."""

FLOW_RTOL = 5e-7
"""... plus this, relative to ``sum_j ∫ |P_j|``: the quadrature's error scales with
the power that flows, not with what is drawn. Moves the arm mostly falls
through draw little while much flows back: q from (1, 0.5) to (-1, -0.5),
gravity on, Ta = T/2 draws 0.122 J while 94 J flow; the default 8 nodes per
piece are 9e-5 off relative to the drawn energy (converged with 16), 1.2e-7
relative to the flow."""


def velocities_at_kinks(traj):
    """Joint velocities at the breakpoints and on a dense grid (piecewise linear)."""
    t = np.concatenate([traj.breakpoints, np.linspace(0.0, traj.duration, 2001)])
    return traj.at_time(t)[1]


def check_move(robot, res, q0, q1, accel_fraction):
    """Start, goal, cycle time, speed limits with the margin, energies by dense grid."""
    q0, q1 = np.asarray(q0, float), np.asarray(q1, float)
    # cycle time: the slowest joint at its speed limit on a trapezoid with Ta = f T
    T = float(np.max(np.abs(q1 - q0) / robot.velocity_limit)) / (1 - accel_fraction)
    assert res.duration == pytest.approx(T, rel=1e-12)
    free = [robot.joint_names.index(n) for n in res.free]
    for traj in (res.reference, res.optimal):
        assert traj.duration == pytest.approx(T, rel=1e-12)
        q, v, _ = traj.at_time(np.array([0.0, traj.duration]))
        np.testing.assert_allclose(q[0], q0, rtol=0, atol=1e-12)
        np.testing.assert_allclose(q[1], q1, rtol=0, atol=1e-9)
        np.testing.assert_allclose(v, 0.0, rtol=0, atol=1e-9)
        peak = np.abs(velocities_at_kinks(traj)).max(axis=0)
        # the bottleneck reaches its limit (that is what sets T), to rounding
        assert np.all(peak <= robot.velocity_limit * (1 + 1e-14))
        # joints with an added law keep the planner's margin below the limit
        # (half of it, for rounding: a margin of the wrong sign gives +1e-10)
        for k in free:
            assert peak[k] <= robot.velocity_limit[k] * (1 - SPEED_MARGIN / 2)
    assert res.energy_opt <= res.energy_ref
    for traj, reported in ((res.reference, res.energy_ref), (res.optimal, res.energy_opt)):
        dense = dense_energies(robot, traj)
        tol = DENSE_RTOL * dense["per_motor"] + FLOW_RTOL * dense["absolute"]
        assert abs(reported - dense["per_motor"]) <= tol, (reported, dense["per_motor"], tol)


@pytest.mark.parametrize("case", TABLE4, ids=lambda c: c.label)
def test_paper_cases_are_optimised_within_the_speed_margin(case):
    """Catches: the speed margin with the wrong sign (1 + SPEED_MARGIN): in cases (c)
    and (d) the optimum lies on the speed bound, the exact check then rejects it
    and scales it back, and only the message says so."""
    robot, q0, q1 = case_robot_and_move(case)
    res = ptpopt.optimize(robot, q0, q1)
    assert res.message == "optimised"
    assert res.status == 0 and res.success and res.bottleneck == ("joint1",)
    check_move(robot, res, q0, q1, 1 / 3)
    assert res.energy_opt < 0.99 * res.energy_ref


MAX_SHARE_NOT_OPTIMISED = 0.05
"""Largest share of drawn moves allowed to end without an added law."""


def test_random_moves_worth_testing_on_the_2r_arm(arm, arm_flat):
    """Random 2R moves where one joint is the bottleneck and the other really moves.

    The strategy draws the bottleneck's displacement in [0.3, 2.5] rad and the
    free joint's as a fraction of it in [0.05, 0.9] (so >= 0.015 rad, never
    tied with the bottleneck), both signs, inside the joint limits. Every
    example checks the whole contract, the energies against a dense grid
    included; the share that ends without an added law (reference kept) is
    counted and must stay below 5 %.
    """
    counts = {"drawn": 0, "reference_kept": 0}

    @settings(
        max_examples=30,
        deadline=None,
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much],
    )
    @given(
        bottleneck=st.integers(0, 1),
        big=st.floats(0.3, 2.5),
        ratio=st.floats(0.05, 0.9),
        signs=st.tuples(st.sampled_from([-1.0, 1.0]), st.sampled_from([-1.0, 1.0])),
        centre=st.tuples(st.floats(-1.5, 1.5), st.floats(-1.5, 1.5)),
        gravity=st.booleans(),
        f=st.floats(0.1, 0.5),
    )
    def one_move(bottleneck, big, ratio, signs, centre, gravity, f):
        robot = arm if gravity else arm_flat
        dq = np.zeros(2)
        dq[bottleneck] = signs[0] * big
        dq[1 - bottleneck] = signs[1] * ratio * big
        q0 = np.asarray(centre) - dq / 2  # within +-2.75 rad: inside +-pi
        q1 = q0 + dq
        res = ptpopt.optimize(robot, q0, q1, accel_fraction=f)
        counts["drawn"] += 1
        assert res.bottleneck == (robot.joint_names[bottleneck],)
        assert res.free == (robot.joint_names[1 - bottleneck],)
        assert res.success
        check_move(robot, res, q0, q1, f)
        if res.status != 0:
            counts["reference_kept"] += 1
            return
        assert res.parameters and res.energy_opt < res.energy_ref
        p = res.parameters[0]
        assert 0 < p.alpha < res.duration and p.h1 != 0.0

    one_move()
    assert counts["drawn"] >= 30
    share = counts["reference_kept"] / counts["drawn"]
    assert share < MAX_SHARE_NOT_OPTIMISED, counts


def test_short_move_of_the_free_joint_finds_the_small_added_law():
    """Issue 13, defect 3: the free joint barely moves, so its optimal added law is tiny.

    A uniform grid in u (step 1/8 of the speed margin) cannot see
    ``|h1| ~ 3e-4 rad/s`` out of a margin of 3.49 rad/s; the issue's dense
    grid over the feasible set found a feasible 0.0024742 J where ptpopt
    returned 0.0025557 J. Every point is checked independently below.
    """
    import numpy as np

    robot = ptpopt.load_robot("planar_2r")
    q0 = [-1.5146996264775674, -2.2567095691065675]
    q1 = [-1.5151732274844296, -0.17426584061321249]
    res = ptpopt.optimize(robot, q0, q1)
    assert res.success and res.status == 0
    assert res.energy_opt <= 0.0024742
    # the dense grid of the issue, computed here: no feasible point of it is lower
    from ptpopt.optimize.double_trapezoid.search import BatchObjective
    from ptpopt.problem import build_problem

    problem = build_problem(robot, q0, q1)
    obj = BatchObjective(problem)
    a, u = np.meshgrid(np.linspace(0.02, 0.98, 60), np.linspace(-0.01, 0.01, 81), indexing="ij")
    X = np.stack([a.ravel(), u.ravel()], axis=-1)[:, None, :]
    assert res.energy_opt <= obj(X).min() * (1 + 1e-9)
    assert res.certificate is not None and res.certificate["stencil"]
