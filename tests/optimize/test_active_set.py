"""The active-set search's pieces checked against independent computations.

- the smooth speed constraints against the exact feasible interval of
  ``h1`` (``PTPProblem.h1_bounds``, breakpoints of the summed law);
- the exact position extremes against dense sampling of the executed law;
- the affine breakpoint maps against the laws' own breakpoints;
- a probe across a wall lands in another order cell;
- on real arms: status 0 with a stencil certificate, limits exact.
"""

from __future__ import annotations

import numpy as np
import pytest

import ptpopt
from ptpopt.model.chains import random_chain_urdf
from ptpopt.optimize import DoubleTrapezoidOptions
from ptpopt.optimize.double_trapezoid.active_set import (
    Breakpoints,
    Constraints,
    kink_probes,
    order_values,
)
from ptpopt.problem import build_problem

SEED = 20261215


@pytest.fixture(scope="module")
def chain_problem(tmp_path_factory):
    path = tmp_path_factory.mktemp("chain") / "chain5.urdf"
    path.write_text(random_chain_urdf(5, seed=5))
    robot = ptpopt.load_robot(path)
    rng = np.random.default_rng(SEED)
    q0, q1 = rng.uniform(-1.5, 1.5, 5), rng.uniform(-1.5, 1.5, 5)
    return build_problem(robot, q0, q1)


def test_speed_constraints_vanish_exactly_at_the_exact_h1_bounds(chain_problem):
    p = chain_problem
    cons = Constraints.of(p)
    nf = len(p.free)
    rng = np.random.default_rng(SEED)
    alpha = rng.uniform(0.03, 0.97, (50, nf)) * p.duration
    lb, ub = p.h1_bounds(p.free, alpha)
    speed = slice(0, 12 * nf)  # the 2 x 6 speed rows come first

    def per_joint(h1):
        c = cons.values(cons.scale(alpha, h1))[:, speed].reshape(50, 2, nf, 6)
        return c.min(axis=(1, 3))  # (50, nf): the tightest speed constraint

    for bound in (ub, lb):
        at = per_joint(bound)
        assert at.min() > -1e-12  # the exact bound is feasible for the smooth form too
        speed_set = np.abs(at) < 1e-9  # where the speed limit (not a position limit) binds
        assert speed_set.mean() > 0.5
        beyond = per_joint(bound * 1.001)
        assert np.all(beyond[speed_set & (np.abs(bound) > 1e-9)] < 0)


def test_position_range_is_the_exact_extreme_of_the_executed_law(chain_problem):
    p = chain_problem
    cons = Constraints.of(p)
    nf = len(p.free)
    rng = np.random.default_rng(SEED + 1)
    alpha = rng.uniform(0.05, 0.95, (4, nf)) * p.duration
    lb, ub = p.h1_bounds(p.free, alpha)
    h1 = np.where(rng.uniform(size=(4, nf)) < 0.5, lb, ub) * rng.uniform(0.2, 1.0, (4, nf))
    qmin, qmax = cons.position_range(alpha, h1)
    t = np.linspace(0.0, p.duration, 200_001)
    for k in range(4):
        traj = p.trajectory(alpha[k], h1[k])
        q = traj.at_time(t)[0][:, list(p.free)]
        # dense samples never beyond the exact extremes, and reach them to O(dt^2)
        assert np.all(q.min(axis=0) >= qmin[k] - 1e-12)
        assert np.all(q.max(axis=0) <= qmax[k] + 1e-12)
        assert np.allclose(q.min(axis=0), qmin[k], atol=1e-8)
        assert np.allclose(q.max(axis=0), qmax[k], atol=1e-8)


def test_breakpoint_maps_are_the_laws_breakpoints(chain_problem):
    p = chain_problem
    bps = Breakpoints.of(p)
    nf = len(p.free)
    a = np.random.default_rng(SEED + 2).uniform(0.05, 0.95, nf)
    traj = p.trajectory(a * p.duration, np.full(nf, 0.01))
    mine = np.sort(bps.times(a) * p.duration)
    theirs = np.unique(traj.breakpoints)
    theirs = theirs[(theirs > 0) & (theirs < p.duration)]
    assert np.allclose(np.unique(np.round(mine, 12)), np.unique(np.round(theirs, 12)))


def test_a_probe_across_a_wall_is_in_another_cell(chain_problem):
    p = chain_problem
    bps = Breakpoints.of(p)
    nf = len(p.free)
    a = np.full(nf, 0.4)
    a[0] = p.accel_time / p.duration  # the first lobe ends at Ta: a wall
    cell = bps.cell(a)
    assert np.min(np.abs(order_values(cell, a))) < 1e-12
    probes = kink_probes(cell, a)
    assert probes
    for b in probes:
        assert np.any(order_values(cell, b) < 0)  # outside this cell
        assert np.all(order_values(bps.cell(b), b) >= -1e-15)  # inside its own


@pytest.mark.slow
@pytest.mark.parametrize("arm", ["ur5", "panda"])
def test_real_arm_moves_converge_with_a_certificate(arm):
    robot = ptpopt.load_robot(arm)
    rng = np.random.default_rng(SEED + 3)
    lo = np.where(np.isfinite(robot.lower), robot.lower, -np.pi)
    hi = np.where(np.isfinite(robot.upper), robot.upper, np.pi)
    done = 0
    for _ in range(6):
        q0 = rng.uniform(lo + 0.2 * (hi - lo), lo + 0.8 * (hi - lo))
        q1 = rng.uniform(lo + 0.2 * (hi - lo), lo + 0.8 * (hi - lo))
        res = ptpopt.optimize(robot, q0, q1, collision=False)
        if res.status == 1:
            continue
        assert res.status == 0, res.message
        assert res.certificate is not None and res.certificate["stencil"]
        assert res.energy_opt <= res.energy_ref
        problem = build_problem(robot, q0, q1)
        assert problem.violations(res.optimal) == []
        done += 1
        if done == 2:
            break
    assert done == 2


def test_own_nnls_matches_scipy():
    from scipy.optimize import nnls as scipy_nnls

    from ptpopt.optimize.double_trapezoid.active_set import nnls

    rng = np.random.default_rng(SEED + 4)
    for _ in range(200):
        m, n = rng.integers(2, 15), rng.integers(1, 20)
        A, b = rng.normal(size=(m, n)), rng.normal(size=m)
        x = nnls(A, b)
        _, r_ref = scipy_nnls(A, b)
        assert np.all(x >= 0)
        assert abs(np.linalg.norm(A @ x - b) - r_ref) < 1e-10


def test_several_starts_are_screened_and_the_result_certified(chain_problem):
    """polish_starts > 1: the grid's best minimum and the best screened other are polished."""
    p = chain_problem
    one = ptpopt.optimize(p.robot, p.q_start, p.q_goal, collision=False)
    three = ptpopt.optimize(
        p.robot, p.q_start, p.q_goal, collision=False,
        law_options=DoubleTrapezoidOptions(polish_starts=3),
    )  # fmt: skip
    for res in (one, three):
        assert res.status == 0 and res.certificate["stencil"]
        assert p.violations(res.optimal) == []
        assert res.energy_opt < res.energy_ref


def _ur5_bench_moves(n: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """``dev/bench/bench_arms.py``'s seed-11 ur5 moves (joints uniform in 20-80 % of range)."""
    robot = ptpopt.load_robot("ur5")
    rng = np.random.default_rng(11)
    lo = np.where(np.isfinite(robot.lower), robot.lower, -np.pi)
    hi = np.where(np.isfinite(robot.upper), robot.upper, np.pi)
    a, b = lo + 0.2 * (hi - lo), lo + 0.8 * (hi - lo)
    return [(rng.uniform(a, b), rng.uniform(a, b)) for _ in range(n)]


@pytest.mark.slow
def test_two_polished_starts_never_end_above_one_and_can_end_lower():
    """polish_starts=2 keeps the one-start polish as a candidate, so it is never higher.

    Move 5: the screen alone (0.2.0 before stop 43) picked a start that ended
    0.108 % of E_ref above the one-start optimum. Move 14: the second polish
    ends in another basin, 1.19 % of E_ref lower (both measured on this
    benchmark, ``bench_arms.py --arms ur5 --moves 40 --polish-starts 2``).
    The final energies are the adaptive ones, and the candidates are ranked
    by the search's quadrature, so "never higher" holds to their accuracy
    (1e-6 of E_ref).
    """
    robot = ptpopt.load_robot("ur5")
    moves = _ur5_bench_moves(15)
    lower = {}
    for k in (5, 14):
        q0, q1 = moves[k]
        one = ptpopt.optimize(robot, q0, q1)
        two = ptpopt.optimize(robot, q0, q1, law_options=DoubleTrapezoidOptions(polish_starts=2))
        for res in (one, two):
            assert res.status == 0 and res.certificate["stencil"], (k, res.message)
        assert two.energy_ref == one.energy_ref
        assert two.energy_opt <= one.energy_opt + 1e-6 * one.energy_ref, k
        assert two.options["polish_starts"] == 2
        lower[k] = (one.energy_opt - two.energy_opt) / one.energy_ref
    assert lower[14] > 0.005, lower


def test_a_polish_creeping_along_a_kink_goes_on_to_a_stationary_point(tmp_path, monkeypatch):
    """``bench_arms.py``'s chain7 move 15 (seed 11): the block-Newton run after the cell
    descent ends where the stencil still finds a lower point. Before KINK_ROUNDS the move
    stopped early (status 2); the pattern steps from the stencil's point reach one that
    passes it, lower, with the certificate. Without them (``kink_rounds=0``) it stops early.
    """
    from ptpopt.optimize.double_trapezoid import solver

    path = tmp_path / "chain7.urdf"
    path.write_text(random_chain_urdf(7, seed=7))
    robot = ptpopt.load_robot(path, gravity=True)
    rng = np.random.default_rng(11)
    lo = np.where(np.isfinite(robot.lower), robot.lower, -np.pi)
    hi = np.where(np.isfinite(robot.upper), robot.upper, np.pi)
    a, b = lo + 0.2 * (hi - lo), lo + 0.8 * (hi - lo)
    q0, q1 = [(rng.uniform(a, b), rng.uniform(a, b)) for _ in range(16)][15]
    now = ptpopt.optimize(robot, q0, q1)
    assert now.status == 0 and now.certificate["stencil"]
    assert now.options["polish_starts"] == 1
    real = solver.polish
    monkeypatch.setattr(solver, "polish", lambda *a, **k: real(*a, **{**k, "kink_rounds": 0}))
    before = ptpopt.optimize(robot, q0, q1)
    assert before.status == 2 and not before.certificate["stencil"]
    assert now.energy_opt < before.energy_opt < now.energy_ref


def test_the_pattern_step_follows_the_stencils_step_doubled_and_stays_in_the_box():
    """``_along``: the lowest of the stencil's point and its step doubled up to 2^10 times."""
    from ptpopt.optimize.double_trapezoid import search
    from ptpopt.problem import ALPHA_RANGE

    class Valley:  # lowest at a = 0.6, u = 0 for the first joint; flat in the second
        def __call__(self, P, nodes):
            return (P[:, 0, 0] - 0.6) ** 2 + P[:, 0, 1] ** 2

    x = np.array([[0.5, 0.0], [0.3, 0.2]])
    better = x.copy()
    better[0, 0] += 1e-3
    y = search._along(Valley(), x, better, 8)
    assert y[0, 0] == pytest.approx(0.5 + 1e-3 * 2**7) and np.array_equal(y[1], x[1])
    # a step towards the box's edge: every candidate clipped, the lowest at the edge
    edge = better.copy()
    edge[0, 0] = x[0, 0] - 1e-3
    y = search._along(lambda P, nodes: P[:, 0, 0], x, edge, 8)
    assert y[0, 0] == ALPHA_RANGE[0]
