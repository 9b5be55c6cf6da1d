"""Tests of the piecewise-linear law and its solver (ptpopt.optimize.piecewise_linear)."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from ptpopt.energy import energy
from ptpopt.exceptions import InvalidInputError
from ptpopt.laws import SumLaw
from ptpopt.laws.piecewise_linear import (
    PiecewiseLinearLaw,
    displacement_weights,
    piecewise_linear,
    zero_displacement_basis,
)
from ptpopt.optimize import PiecewiseLinearOptions, optimize
from ptpopt.optimize.piecewise_linear.constraints import extreme_times
from ptpopt.optimize.piecewise_linear.knots import knot_times, trajectory_from_knots
from ptpopt.paper import TABLE4, case_robot_and_move

SPEED_EPS = 1e-9  # relative slack on the speed limit
POS_ATOL = 1e-12  # [rad] start and goal
DERIV_ATOL = 1e-6  # finite-difference checks of (d, v, a)
BOUND_NODES = 60  # mesh of the bound used here (fast)
BOUND_MESH_REL = 5e-3  # 60 -> 120 intervals lowers bound a by <= 0.27 % (bound.py); margin
CASES = {c.label: c for c in TABLE4}


def _random_law(seed: int, k: int = 9, T: float = 0.8) -> PiecewiseLinearLaw:
    rng = np.random.default_rng(seed)
    knots = np.sort(rng.uniform(0.02 * T, 0.98 * T, k))
    return PiecewiseLinearLaw.from_values(T, knots, rng.normal(size=k))


@pytest.mark.parametrize("seed", range(5))
def test_zero_displacement_exactly(seed: int) -> None:
    law = _random_law(seed)
    d, v, _ = law.at_time(np.array([0.0, law.duration]))
    assert d[0] == 0.0 and d[1] == 0.0
    assert v[0] == 0.0 and v[1] == 0.0
    assert abs(displacement_weights(law.duration, law.knots) @ law.velocities) < 1e-14


@pytest.mark.parametrize("seed", range(3))
def test_derivatives_consistent(seed: int) -> None:
    law = _random_law(seed)
    t = np.linspace(0, law.duration, 40001)
    d, v, a = law.at_time(t)
    # d is the integral of v (trapezoid rule on a piecewise-linear v is exact up to knots)
    integral = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(t))])
    assert np.abs(integral - d).max() < DERIV_ATOL
    away = np.abs(np.subtract.outer(t, law.breakpoints)).min(axis=1) > 1e-3 * law.duration
    assert np.abs(np.gradient(v, t) - a)[away].max() < DERIV_ATOL * np.abs(a).max()


def test_batch_evaluator_matches_laws() -> None:
    T = 0.8
    knots = np.linspace(0.1, 0.7, 7)
    N = zero_displacement_basis(T, knots)
    rng = np.random.default_rng(3)
    W = rng.normal(size=(4, N.shape[1])) @ N.T  # (4, K), zero displacement
    t = np.linspace(0, T, 57)
    d, v, a = piecewise_linear(t, T, knots, W)
    assert d.shape == (4, t.size)
    for b in range(4):
        law = PiecewiseLinearLaw(T, knots, W[b])
        for got, want in zip((d[b], v[b], a[b]), law.at_time(t), strict=True):
            np.testing.assert_allclose(got, want, atol=1e-13)


def test_validation() -> None:
    with pytest.raises(InvalidInputError, match="displacement"):
        PiecewiseLinearLaw(1.0, np.array([0.5]), np.array([1.0]))
    with pytest.raises(InvalidInputError, match="increasing"):
        PiecewiseLinearLaw(1.0, np.array([0.5, 0.4]), np.array([1.0, -1.0]))
    with pytest.raises(InvalidInputError, match="increasing"):
        PiecewiseLinearLaw(1.0, np.array([0.5, 1.0]), np.array([1.0, -1.0]))
    with pytest.raises(InvalidInputError, match="one velocity"):
        PiecewiseLinearLaw.from_values(1.0, np.array([0.5, 0.6]), np.array([1.0]))
    law = _random_law(0)
    assert not law.knots.flags.writeable and not law.velocities.flags.writeable


def test_knot_times_contain_reference_breakpoints() -> None:
    T, Ta = 0.75, 0.25
    tk = knot_times(T, Ta, 16, extra=[0.3, 0.3 + 1e-12])
    assert Ta in tk and T - Ta in tk and 0.3 in tk
    assert np.all(np.diff(tk) > 0) and tk[0] > 0 and tk[-1] < T


def _richer(robot: Any, q0: np.ndarray, q1: np.ndarray, **law_options: Any) -> Any:
    """``law="piecewise-linear"`` with these :class:`PiecewiseLinearOptions`."""
    options = PiecewiseLinearOptions(**law_options)
    return optimize(robot, q0, q1, law="piecewise-linear", law_options=options)


@pytest.fixture(scope="module")
def paper_results() -> dict[str, tuple]:
    out = {}
    for label, case in CASES.items():
        robot, q0, q1 = case_robot_and_move(case)
        out[label] = (robot, q0, q1, optimize(robot, q0, q1), _richer(robot, q0, q1))
    return out


@pytest.mark.parametrize("label", list(CASES))
def test_richer_on_paper_cases(paper_results: dict[str, tuple], label: str) -> None:
    robot, q0, q1, planner, rich = paper_results[label]
    assert rich.success and rich.status == 0
    traj = rich.optimal
    assert traj.duration == pytest.approx(planner.duration, rel=1e-15)
    qs, vs, _ = traj.at_time(np.array([0.0, traj.duration]))
    np.testing.assert_allclose(qs[0], q0, atol=POS_ATOL)
    np.testing.assert_allclose(qs[1], q1, atol=POS_ATOL)
    np.testing.assert_array_equal(vs, 0.0)
    # exact: the velocity is piecewise linear with these breakpoints
    _, vb, _ = traj.at_time(traj.breakpoints)
    assert np.all(np.abs(vb) <= robot.velocity_limit * (1 + SPEED_EPS))
    assert np.all(traj.peak_speed() <= robot.velocity_limit * (1 + SPEED_EPS))
    # the bottleneck keeps its trapezoid
    for name in rich.bottleneck:
        assert traj.law_of(name) is rich.reference.law_of(name)
    assert any(
        isinstance(law, SumLaw) and isinstance(law.added, PiecewiseLinearLaw) for law in traj.laws
    )
    assert energy(robot, traj).total == pytest.approx(rich.energy_opt, rel=1e-12)
    assert rich.energy_opt <= planner.energy_opt <= planner.energy_ref
    assert rich.energy_ref == pytest.approx(planner.energy_ref, rel=1e-12)


@pytest.mark.parametrize("label", ["b", "c"])
def test_richer_not_below_bound(paper_results: dict[str, tuple], label: str) -> None:
    from ..conftest import require

    require("casadi")  # skips locally without it; fails under CI
    from ptpopt import bound

    robot, q0, q1, _, rich = paper_results[label]
    b = bound.energy_bound(robot, q0, q1, variant="a", nodes=BOUND_NODES, levels=1)
    assert rich.energy_opt >= b.energy * (1 - BOUND_MESH_REL) - b.tolerance
    # and it captures most of the saving the bound says is available
    assert (rich.energy_ref - rich.energy_opt) >= 0.9 * (rich.energy_ref - b.energy)


@pytest.mark.parametrize("label", ["b", "d"])
def test_reshaped_bottleneck(paper_results: dict[str, tuple], label: str) -> None:
    robot, q0, q1, _, rich = paper_results[label]
    res = _richer(robot, q0, q1, reshape_bottleneck=True)
    assert res.success
    traj = res.optimal
    assert traj.duration == pytest.approx(rich.duration, rel=1e-15)
    qs, _, _ = traj.at_time(np.array([0.0, traj.duration]))
    np.testing.assert_allclose(qs[0], q0, atol=POS_ATOL)
    np.testing.assert_allclose(qs[1], q1, atol=POS_ATOL)
    _, vb, _ = traj.at_time(traj.breakpoints)
    assert np.all(np.abs(vb) <= robot.velocity_limit * (1 + SPEED_EPS))
    for name in res.bottleneck:
        assert name in res.free  # it carries an added law
    assert res.energy_opt <= rich.energy_opt


MODELS = {
    "shared": dict(bus="shared"),
    "recovery": dict(recovery=0.5),
    "shared+recovery+physical": dict(bus="shared", recovery=0.3, gearbox="physical"),
}


@pytest.mark.parametrize("name", list(MODELS))
def test_richer_with_every_energy_model(name: str) -> None:
    """Issue 15 item 4: the piecewise-linear law minimises the model's drawn energy.

    The returned energies are checked against the independent dense-grid
    integration (tests/independent.py) for the paper-direction gearbox, and
    against :func:`energy` under the same model in every case; the law never
    does worse than the double trapezoid under that model.
    """
    from ptpopt.energy import EnergyModel

    from ..independent import dense_energies

    model = EnergyModel(**MODELS[name])
    robot, q0, q1 = case_robot_and_move(CASES["b"])
    planner = optimize(robot, q0, q1, energy_model=model)
    rich = optimize(robot, q0, q1, energy_model=model, law="piecewise-linear")
    assert rich.success, rich.message
    assert rich.duration == planner.duration
    assert rich.breakdown_opt.model == model and rich.breakdown_ref.model == model
    # strictly better here (measured: 9 %, 5 %, 9 % below the double trapezoid)
    assert rich.energy_opt < planner.energy_opt
    assert rich.energy_ref == pytest.approx(planner.energy_ref, rel=1e-12)
    assert energy(robot, rich.optimal, model=model).total == pytest.approx(
        rich.energy_opt, rel=1e-9
    )
    qs, vs, _ = rich.optimal.at_time(np.array([0.0, rich.duration]))
    np.testing.assert_allclose(qs, [q0, q1], atol=POS_ATOL)
    _, vb, _ = rich.optimal.at_time(rich.optimal.breakpoints)
    assert np.all(np.abs(vb) <= robot.velocity_limit * (1 + SPEED_EPS))
    if model.gearbox == "paper":
        d = dense_energies(robot, rich.optimal)
        pos = d["shared"] if model.bus == "shared" else d["per_motor"]
        drawn = pos - model.recovery * (pos - d["net"])
        assert rich.energy_opt == pytest.approx(drawn, rel=1e-6)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_extreme_times_hold_every_position_peak(seed: int) -> None:
    """Where the piecewise-quadratic positions peak: the times the position limits are imposed."""

    from ptpopt.model.loader import load_robot
    from ptpopt.problem import build_problem

    problem = build_problem(load_robot("planar_2r"), [0.1, 0.5], [1.0, -0.3])
    T = problem.duration
    tk = knot_times(T, problem.accel_time, 6)
    rng = np.random.default_rng(seed)
    W = rng.normal(scale=2.0, size=(2, tk.size))  # large: the velocities cross zero
    traj = trajectory_from_knots(problem, (0, 1), tk, W)
    te = extreme_times(traj)
    assert np.all(np.isin(traj.breakpoints, te)) and te.size > len(traj.breakpoints)
    dense = traj.at_time(np.linspace(0.0, T, 20001))[0]
    at = traj.at_time(te)[0]
    assert np.all(at.max(axis=0) >= dense.max(axis=0) - 1e-12)
    assert np.all(at.min(axis=0) <= dense.min(axis=0) + 1e-12)
