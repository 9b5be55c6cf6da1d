"""Exact derivatives of the search's energy (issue 15 item 2: the gradients).

The positive part's weights, the drawn energy's node sensitivities and the
piecewise-linear objective's gradient, each against central differences of
the function it differentiates; and the root finder those rest on.
"""

from __future__ import annotations

import importlib

import numpy as np
import pytest

import ptpopt
from ptpopt.energy import DriveArrays, EnergyModel, piecewise_energy
from ptpopt.energy.gradient import differentiable, node_sensitivities
from ptpopt.laws.piecewise_linear import zero_displacement_basis
from ptpopt.optimize.double_trapezoid.search import SEARCH_NODES
from ptpopt.optimize.piecewise_linear.knots import knot_times
from ptpopt.optimize.piecewise_linear.objective import KnotObjective
from ptpopt.problem import build_problem

qd = importlib.import_module("ptpopt.energy.quadrature")  # (the package exports a function)

MODELS = [
    EnergyModel(),
    EnergyModel(bus="shared"),
    EnergyModel(recovery=0.4),
    EnergyModel(bus="shared", recovery=0.3, gearbox="physical"),
]
UR5_MOVE = (
    np.array([0, -1.57, 1.57, -1.57, -1.57, 0]),
    np.array([1.2, -1.05, 1.22, -1.75, -1.57, 0.52]),
)


@pytest.mark.parametrize("m", [2, 4, 8])
def test_sign_changes_are_located_to_rounding(m: int) -> None:
    """Regression: the safeguarded Newton bisected again once it had converged
    (a step onto the bracket's end was refused), leaving roots off by ~1e-4."""
    Q = qd.quadrature(m)
    f = np.random.default_rng(m).normal(size=(2000, m))
    fg = f @ Q.to_grid
    p = fg >= 0
    row, col = np.nonzero(p[:, :-1] != p[:, 1:])
    r = qd._roots(f[row], Q, col, fg[row, col], fg[row, col + 1])
    residual = qd.legval_rows(r, f[row] @ Q.to_coef)
    assert np.abs(residual).max() < 1e-12


@pytest.mark.parametrize("m", [2, 4, 8])
def test_positive_part_weights_are_its_derivative(m: int) -> None:
    Q = qd.quadrature(m)
    rng = np.random.default_rng(10 + m)
    f = rng.normal(size=(200, m))
    half = rng.uniform(0.1, 1.0, 200)
    val, w = qd.positive_part_weights(f, Q, half)
    np.testing.assert_allclose(val, qd.positive_part(f, Q, half), rtol=0, atol=1e-15)
    h = 1e-7
    for n in range(m):
        up, down = f.copy(), f.copy()
        up[:, n] += h
        down[:, n] -= h
        fd = (qd.positive_part(up, Q, half) - qd.positive_part(down, Q, half)) / (2 * h)
        np.testing.assert_allclose(w[:, n], fd, rtol=0, atol=1e-7)
    assert np.any((w > 0) & (w < Q.w * half[:, None]))  # some rows do cross zero


@pytest.mark.parametrize("model", MODELS, ids=lambda m: f"{m.bus}-{m.recovery}-{m.gearbox}")
def test_node_sensitivities_match_differences_of_the_drawn_energy(model: EnergyModel) -> None:
    robot = ptpopt.load_robot("ur5")
    drv = DriveArrays.of(robot)
    rng = np.random.default_rng(3)
    K, P, nj, m = 1, 5, robot.n_joints, 4
    tau = rng.normal(size=(K, P, nj, m)) * 20
    vel = rng.normal(size=(K, P, nj, m))
    half = rng.uniform(0.01, 0.1, (K, P))
    Q = qd.quadrature(m)
    E, d_tau, d_vel = node_sensitivities(tau, vel, half, Q, drv, model)

    def drawn(t: np.ndarray, v: np.ndarray) -> float:
        # piecewise_energy from the same node values: a state whose RNEA is ``t``
        return float(_drawn_from_nodes(robot, t, v, half, model)[0])

    assert E[0] == pytest.approx(drawn(tau, vel), rel=1e-12)
    for _ in range(4):
        dt, dv = rng.normal(size=tau.shape), rng.normal(size=vel.shape)
        h = 1e-6
        fd = (drawn(tau + h * dt, vel + h * dv) - drawn(tau - h * dt, vel - h * dv)) / (2 * h)
        assert (d_tau * dt).sum() + (d_vel * dv).sum() == pytest.approx(fd, rel=1e-6)


def _drawn_from_nodes(robot, tau, vel, half, model):
    """piecewise_energy's drawn energy for given node torques and speeds (torque stubbed)."""

    class Stub:
        n_joints = robot.n_joints
        drives = robot.drives
        joint_names = robot.joint_names

        @staticmethod
        def rnea_columns(q, v, a):
            return tau[0].transpose(0, 2, 1).reshape(-1, robot.n_joints).T

    P, m = tau.shape[1], tau.shape[3]
    edges = np.concatenate([[0.0], np.cumsum(2 * half[0])])[None]

    def state(t):
        v = vel.transpose(0, 1, 3, 2)
        return np.zeros_like(v), v, np.zeros_like(v)

    res = piecewise_energy(Stub, edges, state, nodes=m, drives=DriveArrays.of(robot), model=model)
    assert res["drawn"].shape == (1,) and half.shape[1] == P
    return res["drawn"]


@pytest.mark.parametrize("vjp", [True, False], ids=["vjp", "rnea-differences"])
@pytest.mark.parametrize("model", MODELS[:2], ids=["per-motor", "shared"])
def test_knot_objective_gradient_matches_differences(model: EnergyModel, vjp, monkeypatch) -> None:
    """Both pull-backs through the RNEA: its exact VJP, and its differences (prismatic arms)."""
    from ptpopt.model.robot import Robot

    if not vjp:
        monkeypatch.setattr(Robot, "has_rnea_vjp", property(lambda self: False))
    robot = ptpopt.load_robot("ur5")
    prob = build_problem(robot, *UR5_MOVE)
    joints = tuple(prob.free)
    tk = knot_times(prob.duration, prob.accel_time, 16)
    obj = KnotObjective(prob, joints, tk, model=model)
    N = zero_displacement_basis(prob.duration, tk)
    rng = np.random.default_rng(5)
    W = np.einsum("kz,fz->fk", N, 0.05 * rng.normal(size=(len(joints), N.shape[1])))
    g = obj.gradient(W, SEARCH_NODES)
    for _ in range(3):
        D = np.einsum("kz,fz->fk", N, rng.normal(size=(len(joints), N.shape[1])))
        h = 1e-6
        up, down = obj((W + h * D)[None], SEARCH_NODES), obj((W - h * D)[None], SEARCH_NODES)
        assert (g * D).sum() == pytest.approx((up[0] - down[0]) / (2 * h), rel=1e-7)


def test_no_gradient_with_an_inductance(tmp_path) -> None:
    """La > 0 is not differentiated: the objective says so (the search then differences)."""
    robot = ptpopt.load_robot("planar_2r", default_drive=None)
    drives = {n: {"inductance": 1e-3} for n in robot.joint_names}
    la = ptpopt.load_robot("planar_2r", drives=drives)
    assert differentiable(DriveArrays.of(robot)) and not differentiable(DriveArrays.of(la))
    prob = build_problem(la, np.array([0.2, 0.5]), np.array([1.0, 1.2]))
    tk = knot_times(prob.duration, prob.accel_time, 8)
    obj = KnotObjective(prob, tuple(prob.free), tk)
    assert obj.gradient(np.zeros((len(prob.free), tk.size))) is None


@pytest.mark.parametrize("arm", ["panda", "ur10", "ur5"])
@pytest.mark.parametrize("axis", [-2, -1])
def test_friction_torque_and_slope_are_the_two_functions_to_the_bit(arm: str, axis: int) -> None:
    """Panda: Gaz et al.'s sigmoid; ur10: viscous and Coulomb; ur5: its bundled drives."""
    from ptpopt.energy.electrical import friction_slope, friction_torque, friction_torque_and_slope

    drv = DriveArrays.of(ptpopt.load_robot(arm))
    nj = len(drv.resistance)
    v = np.random.default_rng(4).normal(size=(3, nj, 4) if axis == -2 else (3, 4, nj))
    v.flat[0] = 0.0  # Coulomb's sign(0)
    tf, slope = friction_torque_and_slope(v, drv, axis)
    assert np.array_equal(tf, friction_torque(v, drv, axis))
    assert np.array_equal(slope, friction_slope(v, drv, axis))
