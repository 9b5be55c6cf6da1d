"""``PTPProblem.h1_bounds`` keeps the position limits exactly (issue 13, defect 4).

The bounds were found on a 129-point time grid: one move's lower bound came
out -2.37523 instead of the exact -2.37507, leaving the limit by 9e-5 rad at
that bound. Here a move whose position limit binds at most split times is
checked against a brute-force search over 10^6 time samples (plus every
breakpoint) of the laws' own ``at_time``, independent of ``ptpopt/problem/reference.py``.
Each test runs on the numpy code and on the compiled one
(``ptpopt/problem/speed_bounds.py``, which the arms of 3 joints and more take).
"""

from __future__ import annotations

import numpy as np
import pytest

import ptpopt
from ptpopt import _jit
from ptpopt.laws import DoubleTrapezoid
from ptpopt.problem import POSITION_MARGIN, SPEED_MARGIN, build_problem

from ..model.test_robot import ROBOTS

SAMPLES = 1_000_001
"""Time samples of the brute-force search (its own error here is ~4e-10 rad/s)."""


@pytest.fixture(params=["numpy", "compiled"], autouse=True)
def bounds_code(request, monkeypatch):
    """The numpy code (the 2R's default) and the compiled one (numba's, forced here)."""
    if request.param == "compiled" and _jit._numba() is None:
        pytest.skip("numba is not installed")
    monkeypatch.setenv(_jit.JIT_ENV, "1" if request.param == "compiled" else "0")
    return request.param


@pytest.fixture(scope="module")
def tight():
    """The flat 2R arm with joint 2 limited to [1.25, 1.95] rad (the limits bind)."""
    import tempfile
    from pathlib import Path

    text = (ROBOTS / "planar_2r.urdf").read_text()
    limit = (
        '<limit lower="-3.141592653589793" upper="3.141592653589793" '
        'effort="0" velocity="3.490658503988659"/>'
    )
    text = text.replace(
        limit + '\n  </joint>\n\n  <joint name="tool_joint"',
        '<limit lower="1.25" upper="1.95" effort="0" velocity="3.490658503988659"/>\n'
        '  </joint>\n\n  <joint name="tool_joint"',
    )
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "tight.urdf"
        path.write_text(text)
        robot = ptpopt.load_robot(path, gravity=False)
    assert robot.upper[1] == 1.95 and robot.lower[1] == 1.25
    return build_problem(robot, [-0.68, 1.91], [1.07, 1.32])


def brute_force(problem, k, alpha, samples=SAMPLES):
    """``(lb, ub, lb_speed, ub_speed)``: the interval of ``h1`` on sampled times.

    At each sampled time the position and velocity are affine in ``h1``
    (``q_ref + h1 d``, ``v_ref + h1 s``, from the laws' ``at_time``), so the
    feasible ``h1`` is an intersection of intervals. The limits are the ones
    ``h1_bounds`` keeps (its documented margins).
    """
    T = problem.duration
    ref = problem.base(k)
    unit = DoubleTrapezoid(T, alpha, 1.0, problem.accel_ratio)
    t = np.unique(np.concatenate([np.linspace(0.0, T, samples), unit.breakpoints, ref.breakpoints]))
    q, v, _ = ref.at_time(t)
    d, s, _ = unit.at_time(t)
    robot = problem.robot
    span = POSITION_MARGIN * max(1.0, robot.upper[k] - robot.lower[k])
    vlim = robot.velocity_limit[k] * (1 - SPEED_MARGIN)

    def interval(c, g, low, high):
        with np.errstate(divide="ignore", invalid="ignore"):
            up = np.where(g > 0, (high - c) / g, np.where(g < 0, (low - c) / g, np.inf))
            dn = np.where(g > 0, (low - c) / g, np.where(g < 0, (high - c) / g, -np.inf))
        return dn.max(), up.min()

    slb, sub = interval(v, s, -vlim, vlim)
    plb, pub = interval(q, d, robot.lower[k] + span, robot.upper[k] - span)
    return min(max(slb, plb), 0.0), max(min(sub, pub), 0.0), slb, sub


ALPHAS = np.linspace(0.03, 0.97, 9)
"""Split times as fractions of T."""


def test_bounds_match_a_dense_search(tight):
    """Catches: the position limits sampled on a grid instead of solved exactly."""
    k = 1
    alpha = ALPHAS * tight.duration
    lb, ub = tight.h1_bounds(k, alpha)
    binding = 0
    coarse_miss = 0.0
    for i, al in enumerate(alpha):
        blb, bub, slb, sub = brute_force(tight, k, al)
        assert lb[i] == pytest.approx(blb, abs=1e-9)
        assert ub[i] == pytest.approx(bub, abs=1e-9)
        binding += (blb > slb) + (bub < sub)
        # the 129-point grid of the old code: how far it was off on this move
        clb, cub, _, _ = brute_force(tight, k, al, samples=129)
        coarse_miss = max(coarse_miss, abs(clb - blb), abs(cub - bub))
    assert binding >= 6  # the position limits set 8 of the 18 ends: the case tests them
    assert coarse_miss > 1e-4


def test_the_bound_is_where_the_limit_is_reached(tight):
    """At a position-bound ``h1`` the motion touches the limit (to the margin) and
    stays inside; a hair beyond it leaves the limit."""
    k = 1
    assert tight.free == (k,)
    for frac in (0.2, 0.5, 0.8):
        alpha = frac * tight.duration
        lb, ub = (float(x) for x in tight.h1_bounds(k, np.array(alpha)))
        _, _, slb, sub = brute_force(tight, k, alpha, samples=3)
        for h, speed in ((lb, slb), (ub, sub)):
            traj = tight.trajectory(np.array([alpha]), np.array([h]))
            assert tight.violations(traj) == []
            if abs(h - speed) < 1e-9 * abs(speed):
                continue  # the speed limit binds on this side
            q = traj.at_time(np.linspace(0, tight.duration, 200001))[0][:, k]
            robot = tight.robot
            gap = min(q.min() - robot.lower[k], robot.upper[k] - q.max())
            assert 0 < gap < 2 * POSITION_MARGIN * (robot.upper[k] - robot.lower[k]) + 1e-10
            beyond = tight.trajectory(np.array([alpha]), np.array([h * (1 + 1e-6)]))
            assert any("position" in m for m in tight.violations(beyond))


def test_vectorised_over_alpha_and_joints(tight):
    """``(..., len(k))`` alphas give the single-joint bounds entry by entry."""
    T = tight.duration
    alpha = np.linspace(0.05, 0.95, 10).reshape(5, 2) * T
    lb, ub = tight.h1_bounds([1, 1], alpha)
    assert lb.shape == ub.shape == (5, 2)
    for idx in np.ndindex(5, 2):
        one = tight.h1_bounds(1, np.array(alpha[idx]))
        assert (lb[idx], ub[idx]) == (float(one[0]), float(one[1]))
    flat = tight.h1_bounds(1, alpha.ravel())
    np.testing.assert_array_equal(flat[0], lb.ravel())
    np.testing.assert_array_equal(flat[1], ub.ravel())


def test_the_kept_joint_constants_belong_to_their_joints_and_their_robot(tight):
    """``h1_bounds`` keeps each set of joints' limits once: asked in any order the bounds
    are a fresh problem's, and a problem made from it with another robot keeps its own."""
    import dataclasses

    T = tight.duration
    alpha = np.array([[0.3, 0.6], [0.5, 0.2]]) * T
    fresh = build_problem(tight.robot, [-0.68, 1.91], [1.07, 1.32])
    for ks in ([1, 1], [0, 1], [1, 0], [0, 0], [1, 1]):
        got, want = tight.h1_bounds(ks, alpha), fresh.h1_bounds(ks, alpha)
        for g, w in zip(got, want, strict=True):
            np.testing.assert_array_equal(g, w)
    wide = dataclasses.replace(tight.robot, upper=np.full(2, np.pi), lower=np.full(2, -np.pi))
    other = dataclasses.replace(tight, robot=wide)
    narrow, free = tight.h1_bounds([1], alpha[:, :1]), other.h1_bounds([1], alpha[:, :1])
    assert np.all(free[1] >= narrow[1]) and np.any(free[1] > narrow[1])


def test_position_ranges_in_one_evaluation_are_each_joints_own_to_the_bit():
    """The exact position ranges, all joints in one evaluation, give the per-joint ones.

    On ur5 and Panda candidates of the paper's law with velocity zeros inside
    pieces (the ranges' extra times), and a piecewise-linear motion, which is
    not pointwise (BLAS sums) and keeps the per-joint evaluations.
    """
    from ptpopt.laws import PiecewiseLinearLaw
    from ptpopt.laws.motion_law import SumLaw, Trajectory
    from ptpopt.problem.reference import velocity_zeros

    def per_joint(traj, tb, tz, cross):
        n = len(traj.laws)
        cols = [traj.at_time(np.concatenate([tb, tz[cross[:, k], k]]))[0][:, k] for k in range(n)]
        return np.array([c.min() for c in cols]), np.array([c.max() for c in cols])

    rng = np.random.default_rng(3)
    zeros = 0
    for arm in ("ur5", "panda"):
        robot = ptpopt.load_robot(arm)
        q0 = robot.lower + (robot.upper - robot.lower) * rng.uniform(0.3, 0.45, robot.n_joints)
        q1 = robot.lower + (robot.upper - robot.lower) * rng.uniform(0.55, 0.7, robot.n_joints)
        p = build_problem(robot, q0, q1)
        for _ in range(10):
            alpha = rng.uniform(0.1, 0.9, len(p.free)) * p.duration
            lb, ub = p.h1_bounds(list(p.free), alpha)
            traj = p.trajectory(alpha, rng.uniform(lb, ub))
            assert traj.pointwise
            tb, _, tz, cross = velocity_zeros(traj)
            zeros += int(cross.sum())
            got = p._position_ranges(traj, tb, tz, cross)
            for g, w in zip(got, per_joint(traj, tb, tz, cross), strict=True):
                assert np.array_equal(g.view(np.int64), w.view(np.int64))
    assert zeros > 20  # the zeros inside pieces were exercised
    robot = ptpopt.load_robot("ur5")
    p = build_problem(robot, np.zeros(6), np.full(6, 0.5))
    T = p.duration
    knots = np.linspace(0, T, 9)[1:-1]
    pl = PiecewiseLinearLaw.from_values(T, knots, rng.uniform(-1, 1, len(knots)))
    laws = tuple(SumLaw(p.base(k), pl) for k in range(6))
    traj = Trajectory(robot.joint_names, laws)
    assert not traj.pointwise
    tb, _, tz, cross = velocity_zeros(traj)
    got = p._position_ranges(traj, tb, tz, cross)
    for g, w in zip(got, per_joint(traj, tb, tz, cross), strict=True):
        assert np.array_equal(g, w)
