"""The optimiser: global optimum on the paper's cases, and its contract."""

from __future__ import annotations

import csv

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import ptpopt
from ptpopt import InvalidInputError
from ptpopt.exceptions import JointLimitViolation
from ptpopt.optimize import DoubleTrapezoidOptions, PiecewiseLinearOptions
from ptpopt.optimize.double_trapezoid.search import BatchObjective
from ptpopt.outputs.writers import write_csv
from ptpopt.problem import ALPHA_RANGE, build_problem

from ..model.test_robot import ROBOTS

SPEED_TOL = 1e-12
"""Relative tolerance on speed limits (the planner keeps a 1e-10 margin)."""

CSV_ENERGY_RTOL = 1e-6
"""Energy recomputed from CSV samples vs the reported one, beyond the sampling error.

The power jumps where an acceleration jumps, between two samples; the
trapezoid rule's error on such an interval is at most ``dt`` times the jump,
elsewhere about ``dt^3 |P''| / 12``, and at a kink of ``max(P, 0)`` up to
``dt^2`` times the slope change over 8. The recomputed energy must agree to
within those (estimated from the CSV itself) plus this relative tolerance."""


def check_contract(robot, res):
    """Start, goal, T, speed and position limits, energy order."""
    T = res.duration
    assert res.optimal.duration == res.reference.duration == T
    q, v, _ = res.optimal.at_time(np.array([0.0, T]))
    np.testing.assert_allclose(q[0], res.q_start, rtol=0, atol=1e-12)
    np.testing.assert_allclose(q[1], res.q_goal, rtol=0, atol=1e-9)
    np.testing.assert_allclose(v, 0.0, atol=1e-9)
    # velocity is piecewise linear: the breakpoints give the exact maximum
    for traj in (res.optimal, res.reference):
        assert np.all(traj.peak_speed() <= robot.velocity_limit * (1 + SPEED_TOL))
        t = traj.sample(T / 997)
        qs, vs, _ = traj.at_time(t)
        assert np.all(np.abs(vs) <= robot.velocity_limit * (1 + SPEED_TOL))
        assert np.all(qs >= robot.lower) and np.all(qs <= robot.upper)
    for law in res.optimal.laws:
        if isinstance(law, ptpopt.laws.SumLaw):
            d, _, _ = law.added.at_time(np.array([T]))
            assert abs(d[0]) < 1e-12
    assert res.energy_opt <= res.energy_ref
    assert res.success


def test_paper_cases_reach_the_dense_grid_optimum(paper_case):
    label, robot, q0, q1 = paper_case
    res = ptpopt.optimize(robot, q0, q1)
    check_contract(robot, res)
    assert res.bottleneck == ("joint1",) and res.free == ("joint2",)
    assert res.status == 0 and res.saving_percent > 1.0
    # dense grid over the whole feasible (alpha, h1) set: 150 x 151 points
    obj = BatchObjective(build_problem(robot, q0, q1))
    a, u = np.meshgrid(np.linspace(*ALPHA_RANGE, 150), np.linspace(-1, 1, 151), indexing="ij")
    X = np.stack([a.ravel(), u.ravel()], axis=-1)[:, None, :]
    E = np.concatenate([obj(X[k : k + 4000]) for k in range(0, len(X), 4000)])
    assert res.energy_opt <= E.min() * (1 + 1e-9), (label, res.energy_opt, E.min())
    # the reported parameters reproduce the reported energy
    p = res.parameters[0]
    lb, ub = p.h1_bounds
    assert lb <= p.h1 <= ub and 0 < p.alpha < res.duration
    assert p.h2 == pytest.approx(p.h1 * p.alpha / (res.duration - p.alpha))


def test_result_is_deterministic(arm):
    q0, q1 = np.array([-0.68, 1.91]), np.array([1.07, 1.32])
    r1, r2 = ptpopt.optimize(arm, q0, q1), ptpopt.optimize(arm, q0, q1)
    assert r1.energy_opt == r2.energy_opt and np.array_equal(r1.x, r2.x)


def _csv_energy(robot, path):
    """Energy of each law from the CSV columns alone, with its sampling error bound."""
    with open(path) as fh:
        rows = list(csv.DictReader(fh))
    out = {}
    for law in ("reference", "optimal"):
        sel = [r for r in rows if r["law"] == law]
        t = np.array([float(r["t"]) for r in sel])
        acc = np.array([[float(r[f"a_{n}"]) for n in robot.joint_names] for r in sel])
        jumps = np.any(np.abs(np.diff(acc, axis=0)) > 1e-9, axis=1)  # intervals with a breakpoint
        total, bound = 0.0, 0.0
        for name in robot.joint_names:
            d = robot.drives[name]
            v = np.array([float(r[f"v_{name}"]) for r in sel])
            tau = np.array([float(r[f"tau_{name}"]) for r in sel])
            i = tau / (d.efficiency * d.gear_ratio * d.torque_constant)
            P = np.maximum((d.resistance * i + d.kv * d.gear_ratio * v) * i, 0)
            total += np.trapezoid(P, t)
            bound += np.sum((np.abs(np.diff(P)) * np.diff(t))[jumps])
            # the trapezoid rule's own error: dt^3 |P''| / 12 where P is smooth,
            # up to dt^2 |slope change| / 8 at a kink of max(P, 0); |diff2(P)| dt / 4
            # covers both with a margin
            bound += np.sum(np.abs(np.diff(P, 2))) * np.diff(t).max() / 4
            # where the power changes sign inside an interval, the kink of max(P, 0) has
            # no sample on one side, so the second differences miss it (a move that starts
            # downhill: P > 0 at t = 0 only, for under a microsecond): up to dt max / 2
            sign = (P[:-1] > 0) != (P[1:] > 0)
            bound += np.sum((np.maximum(P[:-1], P[1:]) * np.diff(t))[sign]) / 2
        out[law] = (total, bound)
    return out


angles = st.floats(-2.8, 2.8)


@settings(
    max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    q0=st.tuples(angles, angles),
    q1=st.tuples(angles, angles),
    g=st.booleans(),
    f=st.floats(0.1, 0.5),
)
def test_random_moves_on_the_2r_arm(arm, arm_flat, tmp_path, q0, q1, g, f):
    robot = arm if g else arm_flat
    if np.max(np.abs(np.subtract(q1, q0))) < 1e-3:
        return
    res = ptpopt.optimize(robot, q0, q1, accel_fraction=f)
    check_contract(robot, res)
    if res.parameters:
        path = tmp_path / "traj.csv"
        write_csv(path, robot, res)  # the CLI's default: 1 ms
        e = _csv_energy(robot, path)
        for law, reported in (("reference", res.energy_ref), ("optimal", res.energy_opt)):
            value, sampling = e[law]
            assert abs(value - reported) <= sampling + CSV_ENERGY_RTOL * reported


@settings(
    max_examples=8, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(n=st.integers(3, 6), seed=st.integers(0, 10_000), data=st.data())
def test_random_moves_on_random_chains(chain_factory, n, seed, data):
    robot = chain_factory(n, seed % 5)
    rng = np.random.default_rng(seed)
    q0 = rng.uniform(-2.5, 2.5, n)
    q1 = np.clip(q0 + rng.uniform(-1.5, 1.5, n), -3.0, 3.0)
    res = ptpopt.optimize(robot, q0, q1)
    check_contract(robot, res)
    assert len(res.free) == n - len(res.bottleneck)


def test_position_limits_bind_and_hold(tmp_path):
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
    path = tmp_path / "tight.urdf"
    path.write_text(text)
    tight = ptpopt.load_robot(path, gravity=False)
    assert tight.upper[1] == 1.95
    free = ptpopt.load_robot("planar_2r", gravity=False)
    q0, q1 = [-0.68, 1.91], [1.07, 1.32]
    res_free = ptpopt.optimize(free, q0, q1)
    res = ptpopt.optimize(tight, q0, q1)
    check_contract(tight, res)
    # the unconstrained optimum leaves [1.25, 1.95]; the constrained one does not
    qs = res_free.optimal.at_time(res_free.optimal.sample(1e-3))[0][:, 1]
    assert qs.max() > 1.95 or qs.min() < 1.25
    assert res.energy_opt > res_free.energy_opt


def test_reference_kept_when_every_joint_is_at_its_limit(arm):
    res = ptpopt.optimize(arm, [0.0, 0.0], [1.0, 1.0])
    assert res.success and res.status == 1 and "speed limit" in res.message
    assert res.energy_opt == res.energy_ref and res.optimal is res.reference
    assert set(res.bottleneck) == {"joint1", "joint2"}


def test_stationary_joint_gets_no_law(arm):
    res = ptpopt.optimize(arm, [0.0, 1.0], [1.0, 1.0])
    assert res.status == 1 and res.free == ()
    res = ptpopt.optimize(arm, [0.0, 1.0], [1.0, 1.0], optimize_stationary=True)
    assert res.free == ("joint2",)
    check_contract(arm, res)


def test_bad_input(arm):
    with pytest.raises(InvalidInputError, match="zero-length"):
        ptpopt.optimize(arm, [0.1, 0.2], [0.1, 0.2])
    with pytest.raises(JointLimitViolation, match="start.*joint1"):
        ptpopt.optimize(arm, [4.0, 0.0], [0.0, 0.0])
    with pytest.raises(JointLimitViolation, match="goal.*joint2"):
        ptpopt.optimize(arm, [0.0, 0.0], [0.0, -3.5])
    with pytest.raises(InvalidInputError, match="NaN"):
        ptpopt.optimize(arm, [np.nan, 0.0], [0.0, 1.0])
    with pytest.raises(InvalidInputError, match="shape"):
        ptpopt.optimize(arm, [0.0, 0.0, 0.0], [0.0, 1.0, 0.0])
    with pytest.raises(InvalidInputError, match="unknown law.*double-trapezoid"):
        ptpopt.optimize(arm, [0.0, 0.0], [0.0, 1.0], law="spline")
    with pytest.raises(InvalidInputError, match="accel_fraction"):
        ptpopt.optimize(arm, [0.0, 0.0], [0.0, 1.0], accel_fraction=0.7)


def test_accel_time_in_seconds(arm):
    res = ptpopt.optimize(arm, [-0.68, 1.91], [1.07, 1.32], accel_time=0.1)
    assert res.accel_time == 0.1
    assert res.duration == pytest.approx((1.07 + 0.68) / arm.velocity_limit[0] + 0.1)
    check_contract(arm, res)


def test_reference_and_optimum_use_the_same_quadrature(arm):
    """Regression: with nodes=2 the optimum was evaluated with the default 8 nodes."""
    res = ptpopt.optimize(arm, [-0.68, 1.91], [1.07, 1.32], nodes=2)
    assert res.energy_ref == pytest.approx(ptpopt.energy(arm, res.reference, nodes=2).total)
    assert res.energy_opt == pytest.approx(ptpopt.energy(arm, res.optimal, nodes=2).total)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(accel_time=1e-300), "accel_time must be >="),
        (dict(accel_fraction=1e-12), "accel_fraction must be in"),
        (dict(nodes=2.5), "nodes must be an integer"),
        (dict(min_clearance=float("nan")), "min_clearance"),
    ],
)
def test_bad_options_raise(arm, kwargs, message):
    with pytest.raises(InvalidInputError, match=message):
        ptpopt.optimize(arm, [0.0, 1.0], [0.5, 1.2], **kwargs)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(grid=(2,)), "grid must be two integers"),
        (dict(grid=(1, 5)), r"grid must be at least \(2, 3\)"),
        (dict(sweeps=0), "sweeps must be an integer >= 1"),
        (dict(polish_starts=0), "polish_starts must be an integer >= 1"),
        (dict(maxiter=2.5), "maxiter must be an integer >= 1"),
    ],
)
def test_bad_search_options_raise(kwargs, message):
    with pytest.raises(InvalidInputError, match=message):
        DoubleTrapezoidOptions(**kwargs)
    with pytest.raises(InvalidInputError, match=message):
        PiecewiseLinearOptions(planner=DoubleTrapezoidOptions(**kwargs))


def test_search_options_are_the_law_options_and_recorded_resolved(arm):
    """The grid's defaults depend on the free joints: the result records what ran."""
    q0, q1 = [-0.68, 1.91], [1.07, 1.32]
    res = ptpopt.optimize(arm, q0, q1, collision=False)
    assert res.options["grid"] == [16, 13] and res.options["polish_starts"] == 3
    given = ptpopt.optimize(
        arm, q0, q1, collision=False, law_options=DoubleTrapezoidOptions(grid=(16, 13))
    )
    assert given.energy_opt == res.energy_opt and given.options == res.options
    coarse = ptpopt.optimize(
        arm, q0, q1, collision=False, law_options=DoubleTrapezoidOptions(grid=(4, 3), maxiter=3)
    )
    assert coarse.options["grid"] == [4, 3] and coarse.options["maxiter"] == 3
    assert coarse.nfev < res.nfev
    with pytest.raises(TypeError, match="grid"):  # 0.1's keyword: moved to the law's options
        ptpopt.optimize(arm, q0, q1, grid=(4, 3))


def test_non_numeric_configurations_raise(arm):
    for bad in (["a", "b"], [0, 1j], "0,1"):
        with pytest.raises(InvalidInputError, match="real numbers|shape"):
            ptpopt.optimize(arm, bad, [0.0, 1.0])


def test_the_piecewise_linear_law_starts_from_its_planner_options(arm):
    q0, q1 = [-0.68, 1.91], [1.07, 1.32]
    quick = dict(knots=4, slsqp_maxiter=5, transcription_start=False)
    coarse = DoubleTrapezoidOptions(grid=(4, 3), maxiter=3)
    res = ptpopt.optimize(
        arm, q0, q1, collision=False, law="piecewise-linear",
        law_options=PiecewiseLinearOptions(planner=coarse, **quick),
    )  # fmt: skip
    planner = ptpopt.optimize(arm, q0, q1, collision=False, law_options=coarse)
    assert res.options["grid"] == [4, 3] and res.options["maxiter"] == 3
    assert res.success and res.energy_opt <= planner.energy_opt  # never worse than its start
