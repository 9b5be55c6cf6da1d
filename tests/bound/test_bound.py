"""Tests of ptpopt.bound: the direct-transcription energy bound (issue 7)."""

from __future__ import annotations

import dataclasses
import math
import sys

import numpy as np
import pytest

import ptpopt
from ptpopt.bound import (
    CHECK_SAMPLES,
    SolverUnavailableError,
    energy_bound,
    fine_grid_energy,
)
from ptpopt.collision import DEFAULT_CLEARANCE
from ptpopt.energy import energy
from ptpopt.exceptions import InvalidInputError, PtpoptError
from ptpopt.optimize import optimize
from ptpopt.problem import build_problem

from ..conftest import require

require("casadi")  # skips locally without it; fails under CI

L1, L2 = 0.3, 0.2  # [m], paper Tab. 1
FAST_NODES = 60  # mesh of the fast tests
REL_CHECK = 1e-6  # fine-grid checker against ptpopt.energy on the reference
SPEED_EPS = 1e-9  # relative slack on the speed limit
MESH_REL = 3e-2  # mesh change 60 -> 120 intervals, relative (measured <= 2 %)


def ik_2r(x: float, z: float, elbow: int) -> np.ndarray:
    """2R inverse kinematics [rad]; elbow +1 righty, -1 lefty."""
    c2 = (x * x + z * z - L1 * L1 - L2 * L2) / (2 * L1 * L2)
    q2 = elbow * math.acos(c2)
    return np.array([math.atan2(z, x) - math.atan2(L2 * math.sin(q2), L1 + L2 * math.cos(q2)), q2])


CASES = {"a": (+1, True), "b": (+1, False), "c": (-1, True), "d": (-1, False)}


def case(name: str) -> tuple[ptpopt.Robot, np.ndarray, np.ndarray]:
    elbow, gravity = CASES[name]
    return (
        ptpopt.load_robot("planar_2r", gravity=gravity),
        ik_2r(0.3, 0.0, elbow),
        ik_2r(0.0, 0.4, elbow),
    )


@pytest.fixture(scope="module")
def bounds_a() -> dict[str, object]:
    out = {}
    for name in CASES:
        robot, q0, q1 = case(name)
        out[name] = energy_bound(robot, q0, q1, variant="a", nodes=FAST_NODES, levels=1)
    return out


def test_case_coordinates_match_the_brief() -> None:
    _, q0, q1 = case("a")
    np.testing.assert_allclose(q0, [-0.6797, 1.9106], atol=1e-4)
    _, q0, q1 = case("c")
    np.testing.assert_allclose(q0, [0.6797, -1.9106], atol=1e-4)


@pytest.mark.parametrize("name", list(CASES))
def test_planner_never_beats_the_bound(name: str, bounds_a: dict[str, object]) -> None:
    robot, q0, q1 = case(name)
    b = bounds_a[name]
    res = optimize(robot, q0, q1)
    assert b.success, b.message
    assert b.tolerance < 1e-3 * b.energy
    assert res.energy_opt >= b.energy - b.tolerance
    assert res.energy_ref >= res.energy_opt
    # the bound found a real saving beyond the reference
    assert b.energy < res.energy_ref - 0.01
    assert b.energy_ref == pytest.approx(res.energy_ref, rel=REL_CHECK)


@pytest.mark.parametrize("name", ["a", "b"])
def test_bound_motion_keeps_the_constraints(name: str, bounds_a: dict[str, object]) -> None:
    robot, q0, q1 = case(name)
    b = bounds_a[name]
    problem = build_problem(robot, q0, q1)
    assert b.duration == problem.duration
    np.testing.assert_allclose(b.q[0], q0, atol=1e-12)
    np.testing.assert_allclose(b.q[-1], q1, atol=1e-9)
    np.testing.assert_allclose(b.v[[0, -1]], 0.0, atol=1e-12)
    assert np.all(np.abs(b.v) <= robot.velocity_limit * (1 + SPEED_EPS))
    # variant a: the bottleneck joint keeps its trapezoid exactly
    t = np.linspace(0, b.duration, 1001)
    qb, vb, _ = b.at_time(t)
    qr, vr, _ = problem.reference.at_time(t)
    for k in problem.bottleneck:
        np.testing.assert_allclose(qb[:, k], qr[:, k], atol=1e-9)
        np.testing.assert_allclose(vb[:, k], vr[:, k], atol=1e-9)
    # the free joint does move off its reference
    free = problem.free[0]
    assert np.max(np.abs(qb[:, free] - qr[:, free])) > 1e-3
    # the reported energy is the independent fine-grid value of this motion
    e = fine_grid_energy(robot, b.at_time, b.duration, breakpoints=b.t)
    assert e.sum() == pytest.approx(b.energy, rel=1e-12)
    np.testing.assert_allclose(b.joint_energy, e, rtol=1e-12)


def test_fine_grid_checker_agrees_with_energy_module() -> None:
    robot, q0, q1 = case("c")
    ref = build_problem(robot, q0, q1).reference
    e = fine_grid_energy(robot, ref.at_time, ref.duration, CHECK_SAMPLES, ref.breakpoints)
    assert e.sum() == pytest.approx(energy(robot, ref).total, rel=REL_CHECK)


@pytest.mark.parametrize("name", ["b", "d"])
def test_variant_b_is_below_variant_a(name: str, bounds_a: dict[str, object]) -> None:
    robot, q0, q1 = case(name)
    a = bounds_a[name]
    b = energy_bound(robot, q0, q1, variant="b", nodes=FAST_NODES, levels=1)
    assert b.success, b.message
    assert b.energy <= a.energy + a.tolerance + b.tolerance


def test_current_limit_binds() -> None:
    robot, q0, q1 = case("b")
    free = energy_bound(robot, q0, q1, variant="a", nodes=FAST_NODES, levels=1)
    t = np.linspace(0, free.duration, 4001)
    qs, vs, as_ = free.at_time(t)
    tau = robot.inverse_dynamics(qs, vs, as_)
    d = robot.drives["joint2"]
    peak = np.abs(tau[:, 1]).max() / (d.efficiency * d.gear_ratio * d.torque_constant)
    cap = 0.8 * peak  # [A]
    drives = {n: robot.drives[n] for n in robot.joint_names}
    drives["joint2"] = dataclasses.replace(d, max_current=cap)
    limited = ptpopt.load_robot("planar_2r", gravity=False, drives=drives)
    b = energy_bound(limited, q0, q1, variant="a", nodes=FAST_NODES, levels=1)
    assert b.success, b.message
    qs, vs, as_ = b.at_time(t)
    cur = np.abs(limited.inverse_dynamics(qs, vs, as_)[:, 1]) / (
        d.efficiency * d.gear_ratio * d.torque_constant
    )
    assert cur.max() <= cap * 1.02  # limits hold at the quadrature points
    assert b.energy >= free.energy - free.tolerance


def test_bad_input() -> None:
    robot, q0, q1 = case("b")
    with pytest.raises(InvalidInputError, match="variant"):
        energy_bound(robot, q0, q1, variant="c")
    with pytest.raises(InvalidInputError, match="nodes"):
        energy_bound(robot, q0, q1, nodes=2)
    with pytest.raises(InvalidInputError, match="zero-length"):
        energy_bound(robot, q0, q0)


@pytest.mark.parametrize("name", ["b", "d"])
def test_warm_start_from_the_planner_reaches_the_same_bound(
    name: str, bounds_a: dict[str, object]
) -> None:
    """Starting IPOPT at ptpopt's optimum changes where it starts, not the problem."""
    robot, q0, q1 = case(name)
    cold = bounds_a[name]
    res = optimize(robot, q0, q1, collision=False)
    warm = energy_bound(robot, q0, q1, variant="a", nodes=FAST_NODES, levels=1, start=res)
    assert warm.success, warm.message
    assert warm.energy <= res.energy_opt * (1 + 1e-6)  # it starts there and only descends
    # the same basin: the NLP is not convex and its local optima near the bound sit within
    # 0.12 % of each other (case d, exact Hessian: 7.8203 J cold, 7.8297 J from the planner,
    # 7.8266 J with other IPOPT mu_init)
    assert warm.energy == pytest.approx(cold.energy, rel=2e-3)
    t = np.linspace(0, warm.duration, 2001)
    qw, vw, _ = warm.at_time(t)
    qr, vr, _ = res.reference.at_time(t)
    k = [robot.joint_names.index(n) for n in res.bottleneck]
    assert np.abs(qw[:, k] - qr[:, k]).max() < 1e-9  # variant a keeps the bottleneck's law


def test_the_bound_keeps_the_clearance() -> None:
    """A ball on the bound's own path (off the reference's): the bound goes around it."""
    from ptpopt.collision import CollisionChecker

    from ..problem.test_limits import BALL, UR5_MOVE

    robot = ptpopt.load_robot("ur5")
    checker = CollisionChecker(robot, obstacles=[BALL])
    free = energy_bound(robot, *UR5_MOVE, nodes=40, levels=1, collision=False)
    assert free.success and free.min_distance is None
    assert checker.check_trajectory(free).min_distance < -0.02  # through the ball
    hit = energy_bound(robot, *UR5_MOVE, nodes=40, levels=1, collision=checker)
    assert hit.success, hit.message
    assert hit.clearance_points > 0 and "a constraint at" in hit.message
    assert free.clearance_points == 0
    # the guarantee: the clearance at every mesh node (a relaxation of every instant) ...
    nodes = checker.min_distance(np.asarray(hit.q))
    assert nodes.min() >= DEFAULT_CLEARANCE - 1e-6, nodes.min()
    # ... which the final check reports between the nodes (measured: 0.1 mm at the worst,
    # against 3.9 cm into the ball without the constraint)
    fine = checker.check_trajectory(hit, dt=1e-3, margin=DEFAULT_CLEARANCE)
    assert fine.min_distance > -0.005, fine.min_distance
    assert bool(hit.clearance_issue) == (not fine.collision_free)
    assert ("optimistic" in hit.message) == bool(hit.clearance_issue)
    # it pays for going around: measured 16.11 J against 14.97 J
    assert free.energy < hit.energy < hit.energy_ref


def test_the_clearance_carries_to_the_finer_mesh() -> None:
    """Two meshes (20, 40 intervals) around the ball: the finer one imposes it at once.

    Measured before the finer mesh took the coarser one's constrained nodes and
    the distances' differences lost coal's cached guess: IPOPT stopped at its
    iteration limit on the finer mesh (500 iterations); now Solve_Succeeded in 77 + 47.
    """
    from ptpopt.collision import CollisionChecker

    from ..problem.test_limits import BALL, UR5_MOVE

    robot = ptpopt.load_robot("ur5")
    checker = CollisionChecker(robot, obstacles=[BALL])
    two = energy_bound(robot, *UR5_MOVE, nodes=40, levels=2, collision=checker)
    assert two.success and two.status == "Solve_Succeeded", two.message
    assert [m.intervals for m in two.mesh] == [20, 40] and two.clearance_points > 0
    assert checker.min_distance(np.asarray(two.q)).min() >= DEFAULT_CLEARANCE - 1e-6


def test_clear_from_coarser_takes_the_neighbours_of_constrained_nodes() -> None:
    """Every finer node within one coarse interval of a constrained node, and the guess's own."""
    from ptpopt.transcription import clearance, spline

    class Far:  # no node near contact: the guess adds its closest node only
        def min_distance(self, q: np.ndarray) -> np.ndarray:
            return 1.0 + np.atleast_2d(q)[:, 0]

    t = np.linspace(0.0, 1.0, 5)
    z = np.zeros((5, 2))
    coarser = spline.Solution(t, z, z, z[:-1], 0.0, "", True, 0, clear_nodes=(2,))
    tn = np.linspace(0.0, 1.0, 9)
    guess = (lambda tt: np.column_stack([1.0 - tt, tt]),)
    got = clearance.clear_from_coarser(tn, guess, coarser, clearance.Clearance(Far(), 1e-3))
    # within 0.25 s of t = 0.5: nodes 2..6; the guess's closest node: t = 1 (node 8)
    assert got.tolist() == [2, 3, 4, 5, 6, 8]


def test_a_reference_that_collides_gets_no_clearance_constraint() -> None:
    """The planner refuses such a move; the bound solves it unconstrained and says why."""
    from ptpopt.collision import CollisionChecker, Obstacle

    robot, q0, q1 = case("a")
    ref = build_problem(robot, q0, q1).reference
    q_mid, _, _ = ref.at_time(0.5 * ref.duration)
    ball = Obstacle("ball", "sphere", (0.02,), tuple(robot.link_positions(q_mid)))
    b = energy_bound(
        robot,
        q0,
        q1,
        nodes=FAST_NODES,
        levels=1,
        collision=CollisionChecker(robot, obstacles=[ball]),
    )
    assert b.success and "the reference itself comes closer" in b.message
    off = energy_bound(robot, q0, q1, nodes=FAST_NODES, levels=1, collision=False)
    assert b.energy == off.energy  # the same problem: nothing was imposed


def test_distance_derivatives_match_differences() -> None:
    """The clearance rows' Jacobian and Hessian callbacks, on a UR5 contact."""
    ca = pytest.importorskip("casadi")
    from ptpopt.collision import CollisionChecker
    from ptpopt.transcription import clearance

    robot = ptpopt.load_robot("ur5")
    clear = clearance.Clearance(CollisionChecker(robot), 1e-3)
    # the forearm in the wrist (-1.9 cm): dev/bench/bench_arms.py's ur5 move 23, its
    # optimum without collision checks at 0.48 s
    base = np.array([-0.366, 3.08, -2.297, 0.814, -2.417, 2.912])
    q = base + np.linspace(-0.05, 0.05, 4)[:, None] * np.array([0, 0, 0, 1, 1, 1])
    K, n = q.shape
    keep: list = []
    x = ca.MX.sym("x", n * K)
    cb = clearance.distance_callback(ca, clear, n, K, keep)
    jac = np.asarray(ca.Function("J", [x], [ca.jacobian(cb(x), x)])(q.ravel()))
    fd = np.zeros_like(jac)
    for i in range(n * K):
        e = np.zeros(n * K)
        e[i] = 1e-6
        fd[:, i] = (clear.distances((q.ravel() + e).reshape(K, n)) - clear.distances(
            (q.ravel() - e).reshape(K, n))) / 2e-6  # fmt: skip
    assert np.abs(fd).max() > 1e-3  # the wrist joints move the distance
    np.testing.assert_allclose(jac, fd, rtol=0, atol=1e-6 * np.abs(fd).max())
    lam = np.array([1.0, -2.0, 0.5, 3.0])
    H = clearance.distance_hessian(clear, q, lam)
    for k in range(K):

        def grad(y: np.ndarray) -> np.ndarray:
            step = np.eye(n) * 1e-6
            return (clear.distances(y + step) - clear.distances(y - step)) / 2e-6

        ref = np.stack([(grad(q[k] + h) - grad(q[k] - h)) / 2e-4 for h in np.eye(n) * 1e-4], axis=1)
        np.testing.assert_allclose(
            H[k], lam[k] * 0.5 * (ref + ref.T), atol=1e-3 * np.abs(ref).max() * abs(lam[k]) + 1e-9
        )


def test_warm_start_must_be_a_motion_of_this_move() -> None:
    robot, q0, q1 = case("b")
    res = optimize(robot, q0, q1, collision=False)
    with pytest.raises(InvalidInputError, match="Trajectory or a Result"):
        energy_bound(robot, q0, q1, nodes=FAST_NODES, levels=1, start=np.zeros(2))
    with pytest.raises(InvalidInputError, match="not a motion of this move"):
        energy_bound(robot, q1, q0, nodes=FAST_NODES, levels=1, start=res)


def test_missing_solver_is_a_clear_error(monkeypatch: pytest.MonkeyPatch) -> None:
    robot, q0, q1 = case("b")
    monkeypatch.setitem(sys.modules, "casadi", None)
    with pytest.raises(SolverUnavailableError, match=r"ptpopt\[bound\]") as info:
        energy_bound(robot, q0, q1)
    assert isinstance(info.value, PtpoptError)


@pytest.mark.slow
@pytest.mark.parametrize("name", list(CASES))
def test_mesh_convergence_and_variants(name: str) -> None:
    robot, q0, q1 = case(name)
    a = energy_bound(robot, q0, q1, variant="a", nodes=120, levels=2)
    b = energy_bound(robot, q0, q1, variant="b", nodes=120, levels=2)
    res = optimize(robot, q0, q1)
    for bound in (a, b):
        assert abs(bound.mesh_change) <= MESH_REL * bound.energy
        assert bound.mesh[-1].intervals == 120 and bound.mesh[0].intervals == 60
    assert res.energy_opt >= a.energy - a.tolerance
    assert b.energy <= a.energy + a.tolerance + b.tolerance


@pytest.mark.parametrize("arm", ["planar_2r", "ur5"])
def test_rnea_hessian_matches_differences_of_the_jacobian(arm: str) -> None:
    """Dynamics.hessian against central differences of J(x)^T mu, every block."""
    from ptpopt.transcription.dynamics import Dynamics

    rng = np.random.default_rng(7)
    robot = ptpopt.load_robot(arm)
    n, P = robot.n_joints, 4
    dyn = Dynamics(robot, P)
    x = rng.uniform(-1.5, 1.5, (P, 3 * n))
    mu = rng.normal(size=(P, n)) * np.geomspace(10, 0.1, n)  # mixed magnitudes
    H = dyn.hessian(x.ravel(), mu.ravel())
    ref = np.empty_like(H)
    step = 1e-3
    for c in range(3 * n):
        e = np.zeros_like(x)
        e[:, c] = step
        jp = np.einsum("pcr,pr->pc", dyn.jacobian((x + e).ravel()), mu)
        jm = np.einsum("pcr,pr->pc", dyn.jacobian((x - e).ravel()), mu)
        ref[:, :, c] = (jp - jm) / (2 * step)
    assert np.abs(ref).max() > 1.0  # the check has something to compare
    np.testing.assert_allclose(H, H.transpose(0, 2, 1), rtol=0, atol=0)
    # forward differences in q (step 1e-4): measured 1.4e-4 (ur5) to 3.6e-4 (Panda) of max|H|
    np.testing.assert_allclose(H, ref, rtol=0, atol=1e-3 * np.abs(ref).max())
    np.testing.assert_array_equal(H[:, 2 * n :, n:], 0.0)  # linear in qddot, no qdot-qddot term


def test_rnea_derivatives_of_free_joints_only() -> None:
    """Dynamics(free=...): the full derivatives' free blocks exactly, zeros elsewhere."""
    from ptpopt.transcription.dynamics import Dynamics

    rng = np.random.default_rng(3)
    robot = ptpopt.load_robot("ur5")
    n, P = robot.n_joints, 3
    free = (0, 2, 3, 5)
    x = rng.uniform(-1.5, 1.5, (P, 3 * n)).ravel()
    mu = rng.normal(size=(P, n)).ravel()
    full, part = Dynamics(robot, P), Dynamics(robot, P, free)
    cols = np.concatenate([np.array(free) + k * n for k in range(3)])
    other = np.setdiff1d(np.arange(3 * n), cols)
    J, Jf = full.jacobian(x), part.jacobian(x)
    H, Hf = full.hessian(x, mu), part.hessian(x, mu)
    assert np.abs(Hf).max() > 1.0 and np.abs(Jf).max() > 1.0
    np.testing.assert_array_equal(Jf[:, cols], J[:, cols])
    np.testing.assert_array_equal(Jf[:, other], 0.0)
    np.testing.assert_array_equal(Hf[:, cols[:, None], cols[None, :]], H[:, cols[:, None], cols])
    np.testing.assert_array_equal(Hf[:, other], 0.0)
    np.testing.assert_array_equal(Hf[:, :, other], 0.0)
    shuffled = Dynamics(robot, P, (5, 0, 3, 2, 3))  # order and repeats do not matter
    np.testing.assert_array_equal(shuffled.hessian(x, mu), Hf)
    with pytest.raises(ValueError, match="outside 0..5"):
        Dynamics(robot, P, (0, 6))


def test_fixed_end_nodes_below_the_floor_are_not_constrained() -> None:
    """A start closer than the floor is a constant row IPOPT cannot satisfy: left out."""
    from types import SimpleNamespace

    from ptpopt.transcription.clearance import Clearance, satisfiable

    robot = ptpopt.load_robot("planar_2r")
    problem = ptpopt.build_problem(robot, [0.0, 0.5], [1.0, 1.0])
    near = {0.0: 0.004, 1.0: 0.02}  # distance by the first joint's position: start, goal
    checker = SimpleNamespace(min_distance=lambda q: np.array([near[float(r[0])] for r in q]))
    spec = Clearance(checker, 0.01)
    assert satisfiable(problem, (spec, np.array([0, 3, 9])), 9)[1].tolist() == [3, 9]
    assert satisfiable(problem, (spec, np.array([3, 4])), 9)[1].tolist() == [3, 4]
    assert satisfiable(problem, (spec, np.array([0])), 9) is None
    near[1.0] = 0.001
    assert satisfiable(problem, (spec, np.array([2, 9])), 9)[1].tolist() == [2]


def test_exact_hessian_reaches_the_limited_memory_bound() -> None:
    """Same problem, two Hessians: the same bound on the 2R arm (case d, variant a)."""
    robot, q0, q1 = case("d")
    exact = energy_bound(robot, q0, q1, nodes=FAST_NODES, levels=1)
    lbfgs = energy_bound(robot, q0, q1, nodes=FAST_NODES, levels=1, hessian="limited-memory")
    assert exact.success and lbfgs.success, (exact.message, lbfgs.message)
    assert exact.energy == pytest.approx(lbfgs.energy, rel=1e-5)
    assert exact.mesh[-1].iterations < lbfgs.mesh[-1].iterations
    with pytest.raises(InvalidInputError, match="hessian"):
        energy_bound(robot, q0, q1, hessian="bfgs")


def test_six_joint_bound_converges_with_the_exact_hessian() -> None:
    """The README's UR5 move: IPOPT's full tolerance met (not merely "acceptable")."""
    robot = ptpopt.load_robot("ur5")
    q0 = [0, -1.57, 1.57, -1.57, -1.57, 0]
    q1 = [1.2, -1.05, 1.22, -1.75, -1.57, 0.52]
    b = energy_bound(robot, q0, q1, nodes=40, levels=1, collision=False)
    assert b.status == "Solve_Succeeded" and b.success, b.message
    assert b.mesh[-1].iterations < 100
    assert b.energy < b.energy_ref
    assert b.tolerance < 1e-2 * b.energy


def test_stopping_at_the_acceptable_level_is_not_a_success(monkeypatch) -> None:
    """Only IPOPT's full tolerance on the finest mesh counts as converged."""
    import ptpopt.bound.certificate as certificate

    solve = certificate.solve_mesh

    def acceptable(*args, **kwargs):
        return dataclasses.replace(solve(*args, **kwargs), status="Solved_To_Acceptable_Level")

    monkeypatch.setattr(certificate, "solve_mesh", acceptable)
    robot, q0, q1 = case("a")
    b = energy_bound(robot, q0, q1, nodes=30, levels=1, collision=False)
    assert not b.success and b.status == "Solved_To_Acceptable_Level"


@pytest.mark.parametrize("with_clearance", [False, True])
def test_hess_lag_is_the_hessian_of_casadis_own_lagrangian(with_clearance: bool) -> None:
    """The assembled IPOPT Hessian against differences of CasADi's gradient of the Lagrangian.

    Both joints of the 2R arm move (no joint is fixed in the NLP itself), so the
    blocks that couple joints, the multiplier mapping and the sparsity order all count;
    with the clearance, the distance rows at three nodes too.
    """
    from ptpopt.bound import mesh_nodes
    from ptpopt.transcription import Clearance, load_casadi, mesh

    ca = load_casadi()
    rng = np.random.default_rng(0)
    robot = ptpopt.load_robot("planar_2r")
    problem = build_problem(robot, [0.1, 0.5], [1.0, -0.3])
    ref = problem.reference
    guess = tuple((lambda t, i=i: ref.at_time(t)[i]) for i in range(3))
    tn = mesh_nodes(problem.duration, problem.accel_time, 6)
    m = mesh.mesh_and_guess(problem, tn, guess, 2)
    clear = None
    if with_clearance:  # a smooth stand-in for the distance: the plumbing is what counts here

        class Smooth:
            def min_distance(self, q: np.ndarray) -> np.ndarray:
                q = np.atleast_2d(q)
                return 0.2 + 0.1 * np.sin(q[:, 0]) * np.cos(2 * q[:, 1]) + 0.05 * q[:, 0] ** 2

            def min_distance_near(self, q: np.ndarray, near: np.ndarray) -> np.ndarray:
                return self.min_distance(near.reshape(-1, near.shape[-1])).reshape(near.shape[:2])

        clear = (Clearance(Smooth(), 1e-3), np.array([1, 3, 5]))
    keep: list = []  # the CasADi callbacks live as long as this list (a named one: not garbage)
    w, f, g, _, _, hess = mesh.build_nlp(ca, robot, m, keep, True, clear=clear)
    lam_f, lam = 0.7, rng.normal(size=g.shape[0])
    x = 0.3 * rng.normal(size=w.shape[0])
    grad = ca.Function("grad", [w], [ca.gradient(lam_f * f + ca.dot(ca.DM(lam), g), w)])
    H = np.array(ca.densify(hess(x, [], lam_f, lam)))
    H = np.triu(H) + np.triu(H, 1).T
    eps = 1e-5
    ref_h = np.empty_like(H)
    for i in range(x.size):
        e = np.zeros_like(x)
        e[i] = eps
        ref_h[:, i] = (np.array(grad(x + e)).ravel() - np.array(grad(x - e)).ravel()) / (2 * eps)
    ref_h = 0.5 * (ref_h + ref_h.T)
    assert np.abs(ref_h).max() > 1.0
    np.testing.assert_allclose(H, ref_h, rtol=0, atol=1e-3 * np.abs(ref_h).max())  # as above
