"""The compiled search loops against their numpy twins (energy, states, speed bounds).

``PTPOPT_JIT=0`` runs the numpy path and ``PTPOPT_JIT=1`` the compiled loops
(numba is a dependency; CI installs it). They must give the same numbers: the motor integrand to
rounding (a few sums in another order), the laws' states and the speed
bounds to the bit (the same operations in the same order).
"""

from __future__ import annotations

import os

import numpy as np
import pytest

import ptpopt
from ptpopt import _jit
from ptpopt.energy import DriveArrays, EnergyModel, quadrature
from ptpopt.energy import fused as fused_module
from ptpopt.energy.quadrature import positive_part, positive_part_weights
from ptpopt.laws.double_trapezoid import double_trapezoid_breakpoints
from ptpopt.optimize.double_trapezoid import states as states_module
from ptpopt.optimize.double_trapezoid.search import SEARCH_NODES, BatchObjective
from ptpopt.optimize.double_trapezoid.states import node_states, numpy_state_function
from ptpopt.problem import ALPHA_RANGE, build_problem

from ..conftest import require
from .test_friction import with_friction

require("numba")

RTOL = 1e-13
"""Agreement of the compiled integrand with numpy, relative to each array's largest value."""


def _moves(robot: ptpopt.Robot, n: int, seed: int) -> list[tuple[np.ndarray, np.ndarray]]:
    rng = np.random.default_rng(seed)
    lo, hi = robot.lower, robot.upper
    lo = np.where(np.isfinite(lo), lo, -np.pi)
    hi = np.where(np.isfinite(hi), hi, np.pi)
    return [
        (
            lo + (hi - lo) * rng.uniform(0.2, 0.8, lo.size),
            lo + (hi - lo) * rng.uniform(0.2, 0.8, lo.size),
        )
        for _ in range(n)
    ]


def _candidates(problem, n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    nf = len(problem.free)
    X = np.empty((n, nf, 2))
    X[..., 0] = rng.uniform(0.02, 0.98, (n, nf))
    X[..., 1] = rng.uniform(-1.0, 1.0, (n, nf))
    X[: n // 4, :, 1] *= 1e-3  # small added laws: power near the reference's
    return X


def _both(monkeypatch, fn):
    monkeypatch.setenv(_jit.JIT_ENV, "0")
    a = fn()
    monkeypatch.setenv(_jit.JIT_ENV, "1")
    assert _jit.enabled(2)
    b = fn()
    return a, b


ARMS = ("planar_2r", "ur5", "panda")
"""The bundled arms: no friction (the paper's 2R), UR-class and Gaz et al.'s Panda friction."""


@pytest.mark.parametrize("arm", ARMS)
@pytest.mark.parametrize(
    "model",
    [
        EnergyModel(),
        EnergyModel(gearbox="physical"),
        EnergyModel(bus="shared"),
        EnergyModel(bus="shared", gearbox="physical", recovery=0.5),
    ],
    ids=["paper", "physical", "shared", "shared-physical-recovery"],
)
def test_compiled_integrand_matches_numpy(monkeypatch, arm: str, model: EnergyModel) -> None:
    """Every output of the search's energy (breakdown, peaks, drawn) on random candidates."""
    robot = ptpopt.load_robot(arm)
    checked = 0
    for q0, q1 in _moves(robot, 3, seed=len(arm)):
        problem = build_problem(robot, q0, q1)
        if not problem.free:
            continue
        obj = BatchObjective(problem, penalty=True, model=model)
        X = _candidates(problem, 24, seed=checked)
        a, b = _both(monkeypatch, lambda obj=obj, X=X: obj.evaluate(X, SEARCH_NODES, peaks="nodes"))
        assert a.keys() == b.keys()
        for key in a:
            scale = max(float(np.abs(a[key]).max()), 1e-300)
            assert np.abs(a[key] - b[key]).max() <= RTOL * scale, (arm, key)
        checked += 1
    assert checked >= 2


def test_compiled_integrand_with_coulomb_steps_and_other_peaks(monkeypatch, chain_factory) -> None:
    """Friction with a sigmoid on a random chain (Coulomb steps split in numpy on both
    paths), and the search's other peak modes."""
    robot = with_friction(chain_factory(5, 7), b=0.3, c=0.8, sigmoid=(0.4, 30.0, 0.05))
    models = (EnergyModel(), EnergyModel(gearbox="physical", bus="shared"))
    for (q0, q1), model in zip(_moves(robot, 2, seed=3), models):
        problem = build_problem(robot, q0, q1)
        obj = BatchObjective(problem, model=model)
        X = _candidates(problem, 16, seed=5)
        for peaks in (False, True, "nodes"):
            a, b = _both(
                monkeypatch,
                lambda obj=obj, X=X, peaks=peaks: obj.evaluate(X, SEARCH_NODES, peaks=peaks),
            )
            for key in a:
                scale = max(float(np.abs(a[key]).max()), 1e-300)
                assert np.abs(a[key] - b[key]).max() <= RTOL * scale, (peaks, key)


@pytest.mark.parametrize("arm", ["ur5", "panda"])
def test_search_energies_are_the_reported_energies(monkeypatch, arm: str) -> None:
    """The search's candidates (compiled torques, fixed rule) against ptpopt.energy (Pinocchio's
    RNEA, adaptive) of the same motions: to 1e-6 with 16 nodes, the Panda with its friction."""
    monkeypatch.setenv(_jit.JIT_ENV, "1")
    robot = ptpopt.load_robot(arm)
    q0, q1 = _moves(robot, 1, seed=7)[0]
    problem = build_problem(robot, q0, q1)
    obj = BatchObjective(problem)
    X = _candidates(problem, 4, seed=2)
    X[0, :, 1] = 0.0  # the reference itself
    alpha, h1 = obj.parameters(X)
    batched = obj.energy_ah(alpha, h1, 16)
    assert robot._compiled_threads.calls  # the candidates' torques were the compiled ones
    for k in range(len(X)):
        reported = ptpopt.energy(robot, problem.trajectory(alpha[k], h1[k])).total
        assert batched[k] == pytest.approx(reported, rel=1e-6), k


def _node_integrals_both(monkeypatch, tau, vel, half, Q, drv, model):
    """:func:`fused.node_integrals` row by row (``_integrals``) and over blocks of rows."""
    out = []
    for per_row in (True, False):
        monkeypatch.setattr(fused_module, "vector_math", lambda per_row=per_row: per_row)
        out.append(fused_module.node_integrals(tau, vel, half, Q, drv, model))
    return out


def _assert_same_words(want: dict, got: dict, label: tuple) -> None:
    """Every array of two ``node_integrals`` results the same as int64 words (``None`` alike)."""
    assert want.keys() == got.keys()
    for key in want:
        x, y = want[key], got[key]
        if x is None:
            assert y is None, (*label, key)
            continue
        xs, ys = (x, y) if key == "node_peaks" else ((x,), (y,))
        for u, w in zip(xs, ys, strict=True):
            assert np.array_equal(np.asarray(u).view(np.int64), np.asarray(w).view(np.int64)), (
                *label,
                key,
            )


@pytest.mark.parametrize("nodes", [2, 4, 8])
def test_the_blocked_integrand_is_the_row_by_row_integrand_to_the_bit(
    monkeypatch, chain_factory, nodes: int
) -> None:
    """Every output of the integrand over blocks of rows is the row-by-row one, bit for bit.

    The ur5 and the Panda, random chains with viscous and Coulomb friction
    with and without Gaz's sigmoid, every gearbox and bus; rows whose power
    changes sign (the roots) or not, speeds through zero, row counts that end
    inside a block, and rows with a NaN or an infinity. Not held: which NaN
    (its sign bit) a sum gives where an input NaN meets one the CPU makes
    (inf - inf), since the compiler may swap an addition's operands (found by
    review: 41 of 192 fuzzed cases of 0, inf and NaN inputs, all NaN against
    NaN in the copper, electromechanical and friction sums).
    """
    monkeypatch.setenv(_jit.JIT_ENV, "1")
    robots = [
        ptpopt.load_robot("ur5"),
        ptpopt.load_robot("panda"),
        with_friction(chain_factory(5, 7), b=0.3, c=0.8, sigmoid=(0.4, 30.0, 0.05)),
        with_friction(chain_factory(4, 9), b=0.2, c=0.5),  # Coulomb's sign, no sigmoid
    ]
    models = [
        EnergyModel(),
        EnergyModel(gearbox="physical"),
        EnergyModel(bus="shared"),
        EnergyModel(bus="shared", gearbox="physical", recovery=0.5),
    ]
    Q = quadrature(nodes)
    rng = np.random.default_rng(nodes)
    signs = 0
    for robot in robots:
        drv = DriveArrays.of(robot)
        nj = robot.n_joints
        for K, P in ((1, 7), (3, 16), (5, 37), (7, 41)):  # up to two blocks and a part
            scale = rng.uniform(0.1, 30.0, nj)
            tau = rng.normal(size=(K, P, nodes, nj)) * scale
            vel = rng.normal(size=(K, P, nodes, nj)) * rng.uniform(0.05, 2.0, nj)
            vel[0, 0, 0, 0] = 0.0
            vel[0, 1, :, 1] = -0.0
            tau[-1, 2, 0, 0] = np.nan
            vel[-1, 3, 1, 1] = np.inf
            half = rng.uniform(1e-3, 0.1, (K, P))
            for model in models:
                a, b = _node_integrals_both(monkeypatch, tau, vel, half, Q, drv, model)
                _assert_same_words(a, b, (robot.name, K, P, model))
                power = a["cur"] * a["volt"]
                signs += int(((power.min(axis=-1) < 0) & (power.max(axis=-1) > 0)).sum())
    assert signs > 100  # the rows through the roots were exercised


@pytest.mark.parametrize("nodes", [2, 4])
def test_candidates_share_their_friction_where_their_speeds_are_the_same(
    monkeypatch, chain_factory, nodes: int
) -> None:
    """The blocked integrand takes a node's sigmoid friction from the candidate before, or
    the first, where its speed is the same: every output the row-by-row integrand's, bit for
    bit, on candidates that share most speeds (one joint's differ, as a gradient's and a
    grid's), with speeds of +0, -0 and NaN where they are shared, on one thread and two."""
    from ptpopt import _threads

    monkeypatch.setenv(_jit.JIT_ENV, "1")
    robots = [
        ptpopt.load_robot("panda"),
        with_friction(chain_factory(5, 7), b=0.3, c=0.8, sigmoid=(0.4, 30.0, 0.05)),
    ]
    Q = quadrature(nodes)
    rng = np.random.default_rng(nodes + 20)
    for robot in robots:
        drv = DriveArrays.of(robot)
        assert drv.sigmoid is not None
        nj = robot.n_joints
        K, P = 9, 41  # more than a block of rows, and pieces that end inside one
        tau = rng.normal(size=(K, P, nodes, nj)) * rng.uniform(0.1, 30.0, nj)
        vel = np.repeat(rng.normal(size=(1, P, nodes, nj)), K, axis=0)
        for k in range(1, K):  # candidate k moves joint k % nj otherwise
            vel[k, :, :, k % nj] += rng.normal(size=(P, nodes)) * 1e-3
        vel[:, 0, 0, 0] = 0.0
        vel[::2, 1, 0, 1] = -0.0
        vel[:, 2, 1, 2] = np.nan
        vel[3, 4, :, 0] = vel[2, 4, :, 0]  # equal to the one before, not to the first
        vel[3, 4, :, 0] += 0.5
        vel[4, 4, :, 0] = vel[3, 4, :, 0]
        assert np.mean(vel[1:] == vel[:1]) > 0.6  # most nodes are shared
        half = rng.uniform(1e-3, 0.1, (K, P))
        for model in (EnergyModel(), EnergyModel(gearbox="physical", bus="shared")):
            want, got = _node_integrals_both(monkeypatch, tau, vel, half, Q, drv, model)
            fused_module._THREADS.clear()  # both choices timed first: some calls split
            with _threads.team_override(2):
                split = [fused_module.node_integrals(tau, vel, half, Q, drv, model)]
                split += [fused_module.node_integrals(tau, vel, half, Q, drv, model)]
            for out in (got, *split):
                _assert_same_words(want, out, (robot.name, model))


def test_compiled_integrand_the_same_bits_on_one_thread_and_two(monkeypatch) -> None:
    """The rows split over two threads (each row alone): every output equal to one thread's."""
    from ptpopt import _threads

    monkeypatch.setenv(_jit.JIT_ENV, "1")
    robot = ptpopt.load_robot("panda")
    q0, q1 = _moves(robot, 1, seed=2)[0]
    problem = build_problem(robot, q0, q1)
    obj = BatchObjective(problem, penalty=True, model=EnergyModel(bus="shared"))
    X = _candidates(problem, 40, seed=1)
    fused_module._THREADS.clear()  # forget earlier timings: both choices are timed first
    with _threads.team_override(2):
        runs = [obj.evaluate(X, SEARCH_NODES, peaks="nodes") for _ in range(4)]
    with _threads.team_override(1):
        runs.append(obj.evaluate(X, SEARCH_NODES, peaks="nodes"))
    timed = fused_module._THREADS[(robot.n_joints, SEARCH_NODES)].times
    assert {k for (_, k) in timed} == {1, 2}
    for r in runs[1:]:
        for key in r:
            assert np.array_equal(r[key], runs[0][key]), key


def test_compiled_positive_part_matches_numpy() -> None:
    """The compiled positive part against quadrature.positive_part, sign changes included."""
    rng = np.random.default_rng(11)
    for m in (2, 4, 8):
        Q = quadrature(m)
        f = rng.normal(size=(3000, m))
        f[:500] += 3.0  # one-signed rows (the coefficient bound decides)
        f[500:1000] = 1e-3 * rng.normal(size=(500, m)) + 1e-3  # near zero
        f[1000:1100] = 0.0
        f[1100:1110, 1] = np.nan  # a NaN row is NaN on both paths (numpy's used to read 0)
        # lines through a grid point, and zero at either end of the piece (both slopes)
        for i, root in enumerate(np.concatenate([Q.grid, [-1.0, 1.0]])):
            f[1200 + 2 * i] = (Q.x - root) * (1 + i)
            f[1201 + 2 * i] = (root - Q.x) * (1 + i)
        f[1300:1400] = np.abs(f[1300:1400])
        f[1300:1400, -1] = -1e-6  # positive but at the last node
        want = positive_part(f, Q, 1.0)
        assert np.isnan(want[1100:1110]).all() and not np.isnan(want[:1100]).any()
        positive = fused_module._compiled()["_positive"]
        rule = tuple(
            np.ascontiguousarray(x)
            for x in (Q.w, Q.grid, Q.to_grid, Q.to_grid_int, Q.to_coef, Q.integ, Q.der_coef)
        )
        G = len(Q.grid)
        work = (np.empty(G), np.empty(m), np.empty(m), np.empty(m + 1))
        got = np.array([positive(row, rule, 8, fused_module.SIGN_MARGIN, work) for row in f])
        scale = np.abs(f).max(axis=1)  # each row to its own scale
        ok = np.isnan(want) & np.isnan(got) | (np.abs(got - want) <= 1e-14 * scale)
        assert ok.all(), (m, np.flatnonzero(~ok)[:5])


def test_compiled_positive_part_weights_match_numpy() -> None:
    """The compiled weights of the exact gradient against quadrature.positive_part_weights."""
    require("numba")
    rng = np.random.default_rng(12)
    for m in (2, 4, 8):
        Q = quadrature(m)
        f = rng.normal(size=(3000, m))
        f[:500] += 3.0  # positive everywhere: the Gauss-Legendre weights
        f[500:1000] = 1e-3 * rng.normal(size=(500, m)) + 1e-3  # near zero, mixed signs
        f[1000:1100] = 0.0
        f[1100:1110, 1] = np.nan  # NaN rows: zero weights, a NaN value, on both paths
        f[1110:1115, 0] = np.inf  # and infinite ones (inf * 0 on the grid is NaN in numpy)
        f[1115:1120, -1] = -np.inf
        f[1200:1300] = -np.abs(f[1200:1300])  # negative at the nodes (maybe not between)
        for i, root in enumerate(np.concatenate([Q.grid, [-1.0, 1.0]])):  # lines through roots
            f[1400 + 2 * i] = (Q.x - root) * (1 + i)
            f[1401 + 2 * i] = (root - Q.x) * (1 + i)
        half = rng.uniform(0.01, 0.2, size=3000)
        with np.errstate(invalid="ignore"):  # numpy's grid of an infinite row: inf * 0
            want_v, want_w = positive_part_weights(f, Q, half)
        got_v, got_w = fused_module.positive_part_weights(
            f.reshape(30, 100, m), Q, half.reshape(30, 100)
        )
        got_v, got_w = got_v.reshape(-1), got_w.reshape(-1, m)
        assert np.isnan(want_v[1100:1120]).all() and np.isnan(got_v[1100:1120]).all()
        assert (got_w[1100:1120] == 0).all() and (want_w[1100:1110] == 0).all()
        scale = np.abs(f).max(axis=1) * half
        ok = np.isnan(want_v) & np.isnan(got_v) | (np.abs(got_v - want_v) <= 1e-14 * scale)
        assert ok.all(), (m, np.flatnonzero(~ok)[:5])
        finite = np.isfinite(f).all(axis=1)  # numpy's weights of an infinite row may be NaN
        assert np.abs(got_w - want_w)[finite].max() <= 1e-14, m  # |weights| <= 2 half
        mixed = (want_w != 0).any(axis=1) & (
            np.abs(want_w - Q.w * half[:, None]).max(axis=1) > 1e-9
        )
        assert mixed.sum() > 500, m  # the sign changes were exercised, not only the shortcuts


def test_the_scalar_lobe_is_the_vectorised_lobe_to_the_bit() -> None:
    """``lobe_at`` (the compiled loops' lobe) against ``lobe``, phase by phase and at the
    breakpoints, as plain Python and compiled."""
    from ptpopt.laws.lobe import lobe, lobe_at

    rng = np.random.default_rng(5)
    start, length = rng.uniform(-1, 1, 400), rng.uniform(0.1, 2, 400)
    ratio, height = rng.uniform(0.05, 0.5, 400), rng.normal(size=400)
    r = ratio * length
    t = start + np.choose(rng.integers(0, 6, 400), [-r, 0 * r, 0.5 * r, r, length - r, length])
    t[:100] = start[:100] + rng.uniform(-0.5, 1.5, 100) * length[:100]
    want = lobe(t, start, length, ratio, height)
    compiled = states_module._compiled()["lobe_at"]
    for fn in (lobe_at, compiled):
        got = np.array([fn(*args) for args in zip(t, start, length, ratio, height)]).T
        for w, g in zip(want, got):
            assert np.array_equal(w, g)


def _sorted_edges(obj, alpha: np.ndarray) -> np.ndarray:
    """The objective's piece boundaries by numpy: its base edges and the laws' inner breakpoints."""
    p = obj.problem
    inner = double_trapezoid_breakpoints(p.duration, alpha, p.accel_ratio)[..., 1:-1]
    base = np.broadcast_to(obj.base_edges, (len(alpha), len(obj.base_edges)))
    return np.sort(np.concatenate([base, inner.reshape(len(alpha), -1)], 1), axis=1)


@pytest.mark.parametrize("arm", ("ur5", "panda"))
def test_compiled_states_are_the_numpy_states_to_the_bit(arm: str) -> None:
    """Positions, speeds and accelerations at the nodes: the same operations, the same bits."""
    robot = ptpopt.load_robot(arm)
    (q0, q1), *_ = _moves(robot, 1, seed=2)
    problem = build_problem(robot, q0, q1)
    obj = BatchObjective(problem)
    alpha, h1 = obj.parameters(_candidates(problem, 12, seed=1))
    T, Ta, r = problem.duration, problem.accel_time, problem.accel_ratio
    edges = _sorted_edges(obj, alpha)
    lo, hi = edges[:, :-1], edges[:, 1:]
    Q = quadrature(SEARCH_NODES)
    t = (lo + hi)[..., None] * 0.5 + (0.5 * (hi - lo))[..., None] * Q.x
    want = numpy_state_function(edges, alpha, h1, T, Ta / T, r, obj.vpk, obj.q0, obj.mix_added)(t)
    got = node_states(
        t, lo, 0.5 * (lo + hi), alpha, h1, T, Ta / T, r, obj.vpk, obj.q0, obj.free_index
    )
    for w, g in zip(want, got):
        assert np.array_equal(np.broadcast_to(w, g.shape), g)


@pytest.mark.parametrize("arm", ("ur5", "panda", "planar_2r"))
def test_compiled_speed_bounds_are_the_numpy_bounds_to_the_bit(monkeypatch, arm: str) -> None:
    """``h1_bounds`` with and without numba: identical, binding position limits included."""
    robot = ptpopt.load_robot(arm)
    compared = 0
    for q0, q1 in _moves(robot, 4, seed=9):
        problem = build_problem(robot, q0, q1)
        if not problem.free:
            continue
        A = np.random.default_rng(compared).uniform(0.01, 0.99, (50, len(problem.free)))
        A *= problem.duration

        def bounds(problem=problem, A=A):
            return (
                *problem.h1_bounds(problem.free, A),
                *problem.h1_bounds(problem.free[0], A[:, 0]),
            )

        for x, y in zip(*_both(monkeypatch, bounds)):
            assert np.array_equal(x, y)
        compared += 1
    # a move that starts at a position limit: the limits bind, the numpy code decides
    lo = np.where(np.isfinite(robot.lower), robot.lower, -np.pi)
    q0 = lo + 1e-3
    q1 = q0 + 0.3 * (np.where(np.isfinite(robot.upper), robot.upper, np.pi) - lo)
    problem = build_problem(robot, q0, q1)
    if problem.free:
        A = np.linspace(0.05, 0.95, 30)[:, None].repeat(len(problem.free), 1) * problem.duration
        for x, y in zip(*_both(monkeypatch, lambda: problem.h1_bounds(problem.free, A))):
            assert np.array_equal(x, y)
    assert compared >= 2


@pytest.mark.parametrize("arm", ("panda", "z1", "ur10"))
def test_compiled_position_bounds_are_the_numpy_bounds_to_the_bit(monkeypatch, arm: str) -> None:
    """Moves near the position limits, split times over the whole range: ``h1_bounds`` with
    the compiled position part equals numpy's to the bit (signed zeros included), and the
    compiled position part ran on many entries."""
    from ptpopt.problem import reference

    ran = []
    compiled = reference.position_interval

    def counting(a, need, *rest):
        ran.append(int(np.sum(need)))
        return compiled(a, need, *rest)

    monkeypatch.setattr(reference, "position_interval", counting)
    robot = ptpopt.load_robot(arm)
    rng = np.random.default_rng(len(arm))
    lo = np.where(np.isfinite(robot.lower), robot.lower, -np.pi)
    hi = np.where(np.isfinite(robot.upper), robot.upper, np.pi)
    compared = 0
    for m in range(6):
        f0, f1 = rng.uniform(0.0, 1.0, lo.size), rng.uniform(0.0, 1.0, lo.size)
        if m % 2 == 0:
            f0 = 0.02 * f0  # near the lower limits
        problem = build_problem(robot, lo + (hi - lo) * (1e-3 + 0.998 * f0), lo + (hi - lo) * f1)
        if not problem.free:
            continue
        A = rng.uniform(0.0, 1.0, (60, len(problem.free))) * problem.duration
        A[:3] = problem.duration * np.array([0.02, 0.5, 0.98])[:, None]
        with np.errstate(all="ignore"):
            a, b = _both(monkeypatch, lambda p=problem, A=A: p.h1_bounds(p.free, A))
        for x, y in zip(a, b, strict=True):
            assert np.array_equal(x.view(np.int64), y.view(np.int64))
        compared += 1
    assert compared >= 3 and sum(ran) > 50


def _box_batches(problem, seed: int) -> list[np.ndarray]:
    """The search's batch shapes in box coordinates, with the entries that are hard to get right.

    One candidate; a gradient's (a base row, then each coordinate moved); a
    coarse grid's row (one joint's ``a`` over a grid, each repeated for every
    ``u``: rows that share ``u`` but not ``a``, and runs of the same ``a``);
    and random rows with ``a`` at 0 and 1 (divisions by zero), signed zeros
    and NaN in ``u`` and ``a``.
    """
    rng = np.random.default_rng(seed)
    nf = len(problem.free)
    one = np.stack([rng.uniform(0.05, 0.95, nf), rng.uniform(-1, 1, nf)], axis=-1)[None]
    grad = np.repeat(one, 1 + 2 * nf, axis=0)
    grad.reshape(1 + 2 * nf, -1)[np.arange(1, 1 + 2 * nf), np.arange(2 * nf)] += 1e-7
    A, U = (g.ravel() for g in np.meshgrid(np.linspace(0.05, 0.95, 9), np.linspace(-1, 1, 7)))
    grid = np.repeat(one, A.size, axis=0)
    grid[:, nf - 1, 0], grid[:, nf - 1, 1] = np.sort(A), U
    odd = np.stack([rng.uniform(0.0, 1.0, (40, nf)), rng.uniform(-1, 1, (40, nf))], axis=-1)
    odd[0, :, 0], odd[1, :, 0] = 0.0, 1.0
    odd[2, :, 1], odd[3, :, 1], odd[4, 0, 1], odd[5, 0, 0] = -0.0, 0.0, np.nan, np.nan
    odd[6] = odd[5]  # the same bits as the row before: NaN included
    odd[9, :, 0] = odd[0, :, 0]  # the same a as the first row, u its own
    return [one, grad, grid, odd]


@pytest.mark.parametrize("arm", ("ur5", "panda", "z1"))
def test_box_parameters_are_the_searchs_alpha_h1_and_bounds_to_the_bit(monkeypatch, arm) -> None:
    """``BatchObjective.parameters_and_bounds`` by one compiled call and by ``h1_bounds`` and
    numpy: the same int64 words, on the search's batch shapes, on moves whose position limits
    bind (the position part changed the speed part's interval on many entries)."""
    from ptpopt.optimize.double_trapezoid import search
    from ptpopt.problem import reference

    monkeypatch.setenv(_jit.JIT_ENV, "1")
    robot = ptpopt.load_robot(arm)
    lo = np.where(np.isfinite(robot.lower), robot.lower, -np.pi)
    hi = np.where(np.isfinite(robot.upper), robot.upper, np.pi)
    moves = _moves(robot, 3, seed=4) + [(lo + 1e-3 * (hi - lo), lo + 0.4 * (hi - lo))]
    compared = narrowed = 0
    for m, (q0, q1) in enumerate(moves):
        problem = build_problem(robot, q0, q1)
        if not problem.free:
            continue
        obj = BatchObjective(problem)
        for X in _box_batches(problem, m):
            with np.errstate(all="ignore"):
                monkeypatch.setattr(search, "BOX_COMPILED", False)
                want = obj.parameters_and_bounds(X)
                monkeypatch.setattr(search, "BOX_COMPILED", True)
                got = obj.parameters_and_bounds(X)
                alone = problem.box_parameters(problem.free, X[0])  # one row, (nf, 2)
                k = tuple(problem.free)
                speed = reference.speed_interval(
                    want[0], problem.duration, problem.accel_ratio,
                    problem.accel_time / problem.duration, problem.base(k[0]).breakpoints,
                    *problem._joint_arrays(k)[2:4],
                )  # fmt: skip
            assert got is not None and alone is not None
            for w, g in zip(want, got, strict=True):
                assert w.shape == g.shape
                assert np.array_equal(w.view(np.int64), g.view(np.int64)), (arm, m, X.shape)
            for w, g in zip(want, alone, strict=True):
                assert np.array_equal(w[0].view(np.int64), g.view(np.int64))
            narrowed += int(np.sum(got[3] < np.maximum(speed[1], 0.0)))
            narrowed += int(np.sum(got[2] > np.minimum(speed[0], 0.0)))
            compared += 1
    assert compared >= 12 and narrowed > 0


def test_box_parameters_hand_back_where_h1_bounds_takes_numpy(monkeypatch) -> None:
    """No compiled loops or acceleration limits: ``box_parameters`` is ``None`` and the search's
    numbers come from ``h1_bounds`` (whose numpy path holds the acceleration limits)."""
    from ptpopt.model.robot import with_acceleration_limits

    robot = ptpopt.load_robot("ur5")
    (q0, q1), *_ = _moves(robot, 1, seed=3)
    monkeypatch.setenv(_jit.JIT_ENV, "1")
    problem = build_problem(robot, q0, q1)
    X = _candidates(problem, 5, seed=0)
    assert problem.box_parameters(problem.free, X) is not None
    limited = with_acceleration_limits(robot, np.full(robot.n_joints, 2.0))
    problem = build_problem(limited, q0, q1)
    assert problem.box_parameters(problem.free, X) is None
    monkeypatch.setenv(_jit.JIT_ENV, "0")
    problem = build_problem(robot, q0, q1)
    assert problem.box_parameters(problem.free, X) is None


def test_compiled_speed_bounds_of_several_joints_far_from_the_limits(monkeypatch) -> None:
    """Where no position limit can bind, ``h1_bounds`` of all free joints at once returns
    the compiled interval (the numpy code is not reached), numpy's to the bit; split
    times at the ends of their range (0 and T: divisions by zero) agree too."""
    from ptpopt.problem import reference

    robot = ptpopt.load_robot("ur5")
    mid = 0.5 * (robot.lower + robot.upper)
    problem = build_problem(robot, mid, mid + np.array([0.4, -0.3, 0.25, 0.2, -0.35, 0.3]))
    nf = len(problem.free)
    assert nf >= 4
    A = np.random.default_rng(3).uniform(0.01, 0.99, (40, nf)) * problem.duration
    ends = np.array([[0.0] * nf, [problem.duration] * nf])
    monkeypatch.setenv(_jit.JIT_ENV, "0")
    with np.errstate(divide="ignore", invalid="ignore"):
        want, want_ends = problem.h1_bounds(problem.free, A), problem.h1_bounds(problem.free, ends)
    monkeypatch.setenv(_jit.JIT_ENV, "1")
    with np.errstate(divide="ignore", invalid="ignore"):
        got_ends = problem.h1_bounds(problem.free, ends)

    def numpy_path(*args, **kwargs):
        raise AssertionError("the numpy code ran")

    monkeypatch.setattr(reference, "double_trapezoid_breakpoints", numpy_path)
    got = problem.h1_bounds(problem.free, A)
    for w, g in zip(want + want_ends, got + got_ends):
        assert np.array_equal(w, g, equal_nan=True)


def test_the_environment_and_the_arm_size_choose_the_path(monkeypatch) -> None:
    """``PTPOPT_JIT=0`` never compiles, ``1`` always; unset, arms from 3 joints on."""
    monkeypatch.setenv(_jit.JIT_ENV, "0")
    assert not _jit.enabled(2) and not _jit.enabled(7)
    monkeypatch.setenv(_jit.JIT_ENV, "1")
    assert _jit.enabled(2) and _jit.enabled(7)
    monkeypatch.delenv(_jit.JIT_ENV)
    assert _jit.AUTO_MIN_JOINTS == 3
    assert not _jit.enabled(2) and _jit.enabled(3) and _jit.enabled(7)
    monkeypatch.setenv(_jit.JIT_ENV, "Off")
    assert not _jit.enabled(7)
    monkeypatch.setenv(_jit.JIT_ENV, "maybe")
    with pytest.raises(ptpopt.InvalidInputError, match="PTPOPT_JIT must be 0 or 1"):
        _jit.enabled(7)


def test_a_search_reads_the_compiled_loops_setting_and_the_team_once(monkeypatch) -> None:
    """Inside ``_jit.held()`` the setting and the team's size are the block's first, whatever
    the environment says later; after it, the environment again. ``optimize()`` searches in
    such a block: the setting the search sees is held, and an environment changed halfway
    through does not switch its loops."""
    from ptpopt import _threads
    from ptpopt.optimize.double_trapezoid import search

    monkeypatch.setenv(_jit.JIT_ENV, "1")
    monkeypatch.setenv(_threads.THREADS_ENV, "2")
    with _jit.held():
        monkeypatch.setenv(_jit.JIT_ENV, "0")
        monkeypatch.setenv(_threads.THREADS_ENV, "1")
        assert _jit.enabled(6) and _jit.setting() == "1" and _threads.team_size() == 2
    assert not _jit.enabled(6) and _threads.team_size() == 1
    monkeypatch.setenv(_jit.JIT_ENV, "yes please")
    with pytest.raises(ptpopt.InvalidInputError, match="PTPOPT_JIT"), _jit.held():
        pass
    monkeypatch.setenv(_jit.JIT_ENV, "1")
    seen = []
    real = search.BatchObjective.energy_ah

    def flipping(self, *args, **kwargs):  # the environment changes during the search
        monkeypatch.setenv(_jit.JIT_ENV, "0")
        seen.append((_jit.setting(), _jit.enabled(6)))
        return real(self, *args, **kwargs)

    monkeypatch.setattr(search.BatchObjective, "energy_ah", flipping)
    robot = ptpopt.load_robot("ur5")
    (q0, q1), *_ = _moves(robot, 1, seed=5)
    ptpopt.optimize(robot, q0, q1, collision=False)
    assert len(seen) > 10 and set(seen) == {("1", True)}
    assert not _jit.enabled(6)  # the next call reads the environment again


_FIRST_COMPILE = """
import logging, sys
logging.basicConfig(level=logging.INFO, format="%(name)s: %(message)s", stream=sys.stdout)
from ptpopt import _jit
from ptpopt.optimize.double_trapezoid import states
lobe_at = states._compiled()["lobe_at"]
print(lobe_at(0.1, 0.0, 1.0, 0.3, 1.0)[0] > 0, flush=True)
if _jit._COMPILE_NOTED:  # a second compile in the same process: no second note
    _jit._note_compile(lobe_at)
"""


def test_a_compile_is_noted_once_and_a_load_from_the_cache_is_not(tmp_path) -> None:
    """The CLI's note that a first run compiles: numba's compile event, in a fresh cache
    folder (a compile), then again on that cache (a load: no note)."""
    import subprocess
    import sys

    pytest.importorskip("numba")
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path), "PTPOPT_JIT": "1"}
    runs = [
        subprocess.run(
            [sys.executable, "-c", _FIRST_COMPILE], env=env, capture_output=True, text=True
        )
        for _ in range(2)
    ]
    for p in runs:
        assert p.returncode == 0 and p.stdout.splitlines()[-1] == "True", p.stderr
    assert runs[0].stdout.count("ptpopt: " + _jit.COMPILE_NOTE) == 1, runs[0].stdout
    assert "compiling" not in runs[1].stdout, runs[1].stdout
    assert any(tmp_path.rglob("*.nbi"))  # the first run filled the cache the second read


def test_a_ctrl_c_inside_compiled_code_stays_a_keyboard_interrupt() -> None:
    """numba turns a SIGINT during its call into a SystemError with the interrupt in the
    chain; ``_jit.call`` raises the interrupt, and passes every other error as it is."""

    def interrupted() -> None:
        try:
            try:
                raise KeyboardInterrupt
            except KeyboardInterrupt as ki:
                raise SystemError("_numba_unpickle returned a result with an exception set") from ki
        except SystemError as inner:
            raise SystemError("CPUDispatcher returned a result with an exception set") from inner

    with pytest.raises(KeyboardInterrupt):
        _jit.call(interrupted)

    def broken() -> None:
        raise SystemError("something else")

    with pytest.raises(SystemError, match="something else"):
        _jit.call(broken)
    assert _jit.call(lambda x: 2 * x, 21) == 42


@pytest.mark.parametrize("arm", ("ur5", "panda", "planar_2r"))
def test_compiled_sqp_rows_are_the_numpy_rows_to_the_bit(monkeypatch, arm: str) -> None:
    """``Constraints.values`` (speed limits at the breakpoints, exact position range)
    with and without numba: identical, on moves whose position limits can bind."""
    from ptpopt.optimize.double_trapezoid.active_set import Constraints

    robot = ptpopt.load_robot(arm)
    lo = np.where(np.isfinite(robot.lower), robot.lower, -np.pi)
    hi = np.where(np.isfinite(robot.upper), robot.upper, np.pi)
    moves = _moves(robot, 3, seed=4) + [(lo + 1e-3, lo + 0.3 * (hi - lo))]  # at a limit
    compared = binding = 0
    for q0, q1 in moves:
        problem = build_problem(robot, q0, q1)
        if not problem.free:
            continue
        cons = Constraints.of(problem)
        nf = len(problem.free)
        rng = np.random.default_rng(compared)
        Z = np.concatenate([rng.uniform(0.02, 0.98, (30, nf)), rng.uniform(-1.5, 1.5, (30, nf))], 1)
        a, b = _both(monkeypatch, lambda cons=cons, Z=Z: cons.values(Z))
        assert a.shape == b.shape and np.array_equal(a, b)
        compared += 1
        binding += bool(cons.pos.any())
    assert compared >= 2 and binding >= 1


def test_the_scalar_breakpoints_are_the_vectorised_ones_to_the_bit() -> None:
    """``breakpoints_into`` (the compiled loops' breakpoints) against
    ``double_trapezoid_breakpoints``, as plain Python and compiled."""
    from ptpopt.laws.double_trapezoid import breakpoints_into
    from ptpopt.problem import speed_bounds

    rng = np.random.default_rng(8)
    T = rng.uniform(0.1, 5, 300)
    al, r = T * rng.uniform(0.02, 0.98, 300), rng.uniform(0.05, 0.5, 300)
    want = double_trapezoid_breakpoints(T, al, r)
    compiled = speed_bounds._compiled()["breakpoints_into"]
    for fn in (breakpoints_into, compiled):
        got = np.empty((300, 7))
        for k in range(300):
            fn(got[k], T[k], al[k], r[k])
        assert np.array_equal(got, want)


def test_the_search_inner_breakpoints_are_the_vectorised_ones_to_the_bit() -> None:
    """``inner_breakpoints`` (the objective's, without broadcasting) against
    ``double_trapezoid_breakpoints[..., 1:-1]``, on batches of several joints."""
    from ptpopt.laws.double_trapezoid import inner_breakpoints

    rng = np.random.default_rng(9)
    for _ in range(20):
        T, r = float(rng.uniform(0.1, 5)), float(rng.uniform(0.05, 0.5))
        al = T * rng.uniform(0.02, 0.98, (int(rng.integers(1, 40)), int(rng.integers(1, 7))))
        got = inner_breakpoints(T, al, r)
        want = double_trapezoid_breakpoints(T, al, r)[..., 1:-1]
        assert got.shape == want.shape
        assert np.array_equal(got.view(np.int64), want.view(np.int64))


def test_the_integrand_constants_follow_the_drives_and_the_rule() -> None:
    """The compiled integrand's constants are kept per drives, rule and model, by identity:
    the same objects give the kept ones; other drives (friction, another rule) their own."""
    robot = ptpopt.load_robot("panda")
    drv = DriveArrays.of(robot)
    plain = drv.without_friction()
    for model in (EnergyModel(), EnergyModel(gearbox="physical", bus="shared")):
        a = fused_module._constants(quadrature(4), drv, model)
        assert fused_module._constants(quadrature(4), drv, model) is a
        b = fused_module._constants(quadrature(4), plain, model)
        assert b is not a and not b[2][0] and a[2][0]  # the friction switch
        assert np.array_equal(b[0][4:], np.zeros_like(b[0][4:]))  # no friction rows
        assert np.array_equal(a[0][6:], drv.sigmoid)
        c = fused_module._constants(quadrature(2), drv, model)
        assert c[1][0].shape == (2,) and a[1][0].shape == (4,)
        assert a[2][2:] == (model.gearbox == "physical", model.bus == "shared")


def test_the_compiled_sums_over_pieces_are_numpys_to_the_bit() -> None:
    """``sum_over_pieces`` against ``x.sum(axis=1)`` on ``(K, P, nj >= 2)`` arrays of
    every scale, with signed zeros, infinities and NaN among them."""
    rng = np.random.default_rng(10)
    for _ in range(200):
        K, P, nj = int(rng.integers(1, 120)), int(rng.integers(1, 90)), int(rng.integers(2, 9))
        xs = [
            rng.standard_normal((K, P, nj)) * 10.0 ** rng.integers(-8, 8, (K, P, nj))
            for _ in range(int(rng.integers(1, 5)))
        ]
        special = rng.random((K, P, nj))
        xs[0][special < 0.01] = -0.0
        xs[-1][special > 0.998] = rng.choice([np.inf, -np.inf, np.nan])
        got = fused_module.sum_over_pieces(xs)
        for g, x in zip(got, xs, strict=True):
            assert np.array_equal(g.view(np.int64), x.sum(axis=1).view(np.int64)), (K, P, nj)
    # another layout numpy may sum pairwise: refused (the caller keeps numpy's sums there)
    x = np.ascontiguousarray(rng.standard_normal((3, 4, 50))).transpose(0, 2, 1)
    with pytest.raises(ValueError, match="C-contiguous"):
        fused_module.sum_over_pieces([x])


@pytest.mark.parametrize(
    "drives", ["panda", "coulomb", "inductance"], ids=["sigmoid", "coulomb", "inductance"]
)
def test_the_search_energies_with_the_compiled_sums_are_numpys_to_the_bit(
    monkeypatch, chain_factory, drives: str
) -> None:
    """Every output of the search's energy with the compiled sums over the pieces and with
    numpy's, bit for bit: friction with a sigmoid or Coulomb steps (cut in numpy after the
    integrand), an inductance (the numpy integrand), both gearboxes and both buses."""
    import dataclasses

    monkeypatch.setenv(_jit.JIT_ENV, "1")
    if drives == "panda":
        robot = ptpopt.load_robot("panda")
    else:
        base = with_friction(chain_factory(5, 4), b=0.3, c=0.8)
        extra = {"inductance": 2e-3} if drives == "inductance" else {}
        robot = ptpopt.load_robot(
            base.source,
            drives={n: dataclasses.replace(d, **extra) for n, d in base.drives.items()},
        )
    compiled = fused_module.sum_over_pieces
    calls = []

    def counted(xs):
        calls.append(len(xs))
        return compiled(xs)

    monkeypatch.setattr(fused_module, "sum_over_pieces", counted)
    models = (EnergyModel(), EnergyModel(gearbox="physical", bus="shared", recovery=0.5))
    for (q0, q1), model in zip(_moves(robot, 2, seed=4), models, strict=True):
        problem = build_problem(robot, q0, q1)
        obj = BatchObjective(problem, penalty=True, model=model)
        X = _candidates(problem, 12, seed=6)
        a = obj.evaluate(X, SEARCH_NODES, peaks="nodes")
        with monkeypatch.context() as mp:
            mp.setattr(fused_module, "sum_over_pieces", lambda xs: [x.sum(axis=1) for x in xs])
            b = obj.evaluate(X, SEARCH_NODES, peaks="nodes")
        assert a.keys() == b.keys()
        for key in a:
            assert np.array_equal(a[key].view(np.int64), b[key].view(np.int64)), (model, key)
    assert len(calls) >= 2  # the compiled sums ran (C-contiguous arrays on every path)


def _held_to(robot: ptpopt.Robot, share: float) -> ptpopt.Robot:
    """``robot`` with every drive's torque, current and voltage limit at ``share`` of the
    reference motion's usual peaks (so that the search's penalty is active)."""
    import dataclasses

    drives = {
        n: dataclasses.replace(
            d, peak_torque=share * 0.5, max_current=share * 5.0, bus_voltage=share * 20.0
        )
        for n, d in robot.drives.items()
    }
    return ptpopt.load_robot(robot.source, drives=drives)


@pytest.mark.parametrize(
    "arm", ["planar_2r", "ur5", "panda", "viscous", "held"], ids=lambda a: str(a)
)
def test_the_compiled_value_is_the_objectives_value_to_the_bit(
    monkeypatch, chain_factory, arm: str
) -> None:
    """The search's value through ``fused.drawn_energies`` against ``evaluate_ah`` and
    ``_value`` (the path it replaces), as int64 words: 2 to 7 joints, no friction, a
    sigmoid and a viscous one, both gearboxes, recovery, the penalty off and on (and active:
    drive limits below the motions' peaks), 1 to 40 candidates, 2 and 4 nodes, a NaN
    candidate; and the compiled value ran."""
    monkeypatch.setenv(_jit.JIT_ENV, "1")
    if arm == "viscous":
        robot = with_friction(chain_factory(5, 3), b=0.4)
    elif arm == "held":
        robot = _held_to(with_friction(chain_factory(6, 8), b=0.2), 0.3)
    else:
        robot = ptpopt.load_robot(arm)
    drawn = fused_module.drawn_energies
    calls = []

    def counted(*args):
        calls.append(args[0].shape[0])
        return drawn(*args)

    monkeypatch.setattr(fused_module, "drawn_energies", counted)
    models = (EnergyModel(), EnergyModel(gearbox="physical", recovery=0.5))
    penalised = 0
    for (q0, q1), model in zip(_moves(robot, 2, seed=5), models, strict=True):
        problem = build_problem(robot, q0, q1)
        if not problem.free:
            continue
        for penalty in (False, True):
            obj = BatchObjective(problem, penalty=penalty, model=model)
            obj.e_ref = 1.7
            for K, nodes in ((0, 4), (1, 4), (11, 4), (40, 2)):
                X = _candidates(problem, K, seed=K + 1)
                if K == 11:
                    X[3, 0, 1] = np.nan
                alpha, h1 = obj.parameters(X)
                got = obj.energy_ah(alpha, h1, nodes)
                res = obj.evaluate_ah(alpha, h1, nodes, peaks="nodes" if penalty else False)
                want = obj._value(res)
                assert np.array_equal(want.view(np.int64), got.view(np.int64)), (model, K)
                penalised += int(np.sum(want > res["drawn"]))
    assert len(calls) >= 6  # the compiled value ran for every batch
    if arm == "held":
        assert penalised >= 20  # the penalty's sums were compared where they are not zero


@pytest.mark.parametrize("case", ["coulomb", "shared", "joints", "numpy"])
def test_the_objective_keeps_its_general_value_where_the_compiled_one_does_not_apply(
    monkeypatch, chain_factory, case: str
) -> None:
    """Coulomb friction (the numpy path cuts the pieces at its steps), a shared bus, more
    than ``DRAWN_MAX_JOINTS`` joints, and the compiled loops off: ``energy_ah`` is
    ``evaluate_ah`` and ``_value``, and the compiled value is not called."""
    monkeypatch.setenv(_jit.JIT_ENV, "0" if case == "numpy" else "1")
    model = EnergyModel(bus="shared") if case == "shared" else EnergyModel()
    if case == "coulomb":
        robot = with_friction(chain_factory(4, 2), b=0.2, c=0.5)
    elif case == "joints":
        robot = chain_factory(fused_module.DRAWN_MAX_JOINTS + 1, 2)
    else:
        robot = chain_factory(4, 2)
    monkeypatch.setattr(
        fused_module, "drawn_energies", lambda *a: pytest.fail("the compiled value ran")
    )
    (q0, q1), *_ = _moves(robot, 1, seed=3)
    problem = build_problem(robot, q0, q1)
    obj = BatchObjective(problem, penalty=True, model=model)
    alpha, h1 = obj.parameters(_candidates(problem, 6, seed=2))
    got = obj.energy_ah(alpha, h1, SEARCH_NODES)
    want = obj._value(obj.evaluate_ah(alpha, h1, SEARCH_NODES, peaks="nodes"))
    assert np.array_equal(want.view(np.int64), got.view(np.int64))
    assert not fused_module.drawn_applies(obj.drives, model, robot.n_joints)


def _front_by_numpy(obj, alpha, h1, nodes):
    """The objective's pieces and node states as numpy and :func:`node_states` make them."""
    problem = obj.problem
    T, Ta, r = problem.duration, problem.accel_time, problem.accel_ratio
    edges = _sorted_edges(obj, alpha)
    lo, hi = edges[:, :-1], edges[:, 1:]
    half = 0.5 * (hi - lo)
    t = (lo + hi)[..., None] * 0.5 + half[..., None] * quadrature(nodes).x
    states = node_states(
        t, lo, 0.5 * (lo + hi), alpha, h1, T, Ta / T, r, obj.vpk, obj.q0, obj.free_index
    )
    return (edges, half, *states)


@pytest.mark.parametrize("arm", ("ur5", "panda", "planar_2r"))
def test_candidate_nodes_are_the_objectives_pieces_and_states_to_the_bit(arm: str) -> None:
    """``candidate_nodes`` (one compiled call) against numpy's breakpoints, sort and node
    times and the compiled states: every array as int64 words, on 1 to 108 candidates and
    2 to 8 nodes, with alpha at both ends of its range, equal alphas (tied breakpoints)
    and h1 = 0."""
    robot = ptpopt.load_robot(arm)
    checked = 0
    for q0, q1 in _moves(robot, 2, seed=11):
        problem = build_problem(robot, q0, q1)
        if not problem.free:
            continue
        obj = BatchObjective(problem)
        T, Ta, r = problem.duration, problem.accel_time, problem.accel_ratio
        for K, nodes in ((1, 4), (13, 4), (108, 2), (7, 8)):
            X = _candidates(problem, K, seed=K)
            X[0, :, 0] = ALPHA_RANGE[0]
            X[-1, :, 0] = ALPHA_RANGE[1]
            if K > 2:
                X[1, :, 0] = X[1, 0, 0]  # every joint's law split at the same time
                X[2, :, 1] = 0.0
            alpha, h1 = obj.parameters(X)
            want = _front_by_numpy(obj, alpha, h1, nodes)
            got = states_module.candidate_nodes(
                alpha, h1, obj.base_edges, quadrature(nodes).x, T, Ta / T, r,
                obj.vpk, obj.q0, obj.free_index,
            )  # fmt: skip
            assert len(got) == len(want)
            for w, g in zip(want, got, strict=True):
                assert w.shape == g.shape
                assert np.array_equal(w.view(np.int64), g.view(np.int64)), (arm, K, nodes)
            checked += 1
    assert checked >= 4


@pytest.mark.parametrize("drives", ["panda", "coulomb"], ids=["sigmoid", "coulomb"])
def test_the_objective_from_the_node_states_is_piecewise_energys_to_the_bit(
    monkeypatch, chain_factory, drives: str
) -> None:
    """The objective's energy through ``candidate_nodes`` and ``piecewise_energy_at_nodes``
    against ``piecewise_energy`` with the state function (the path before them): every
    output as int64 words, for friction with a sigmoid or Coulomb steps, both gearboxes,
    both buses, recovery and every peak mode; and the fused path ran."""
    from ptpopt.energy.integrate import piecewise_energy
    from ptpopt.optimize.double_trapezoid import search as search_module

    monkeypatch.setenv(_jit.JIT_ENV, "1")
    if drives == "panda":
        robot = ptpopt.load_robot("panda")
    else:
        robot = with_friction(chain_factory(5, 9), b=0.3, c=0.8)
    calls = []
    front = states_module.candidate_nodes

    def counted(*args):
        calls.append(len(args[0]))
        return front(*args)

    monkeypatch.setattr(search_module, "candidate_nodes", counted)
    models = (
        EnergyModel(),
        EnergyModel(gearbox="physical"),
        EnergyModel(gearbox="physical", bus="shared", recovery=0.5),
    )
    for (q0, q1), model in zip(_moves(robot, 3, seed=8), models, strict=True):
        problem = build_problem(robot, q0, q1)
        obj = BatchObjective(problem, penalty=True, model=model)
        alpha, h1 = obj.parameters(_candidates(problem, 11, seed=3))
        T, Ta, r = problem.duration, problem.accel_time, problem.accel_ratio
        edges = _sorted_edges(obj, alpha)
        state = states_module.state_function(
            edges, alpha, h1, T, Ta / T, r, obj.vpk, obj.q0, obj.free_index, obj.mix_added
        )
        for peaks in (False, True, "nodes"):
            got = obj.evaluate_ah(alpha, h1, SEARCH_NODES, peaks=peaks)
            want = piecewise_energy(
                robot, edges, state, nodes=SEARCH_NODES, peaks=peaks, drives=obj.drives,
                model=model, compiled_rnea=True,
            )  # fmt: skip
            assert got.keys() == want.keys()
            for key in want:
                assert np.array_equal(want[key].view(np.int64), got[key].view(np.int64)), (
                    model,
                    peaks,
                    key,
                )
    assert len(calls) == 9  # three models, three peak modes: the fused path every time


def test_an_inductance_keeps_the_state_function(monkeypatch, chain_factory) -> None:
    """Drives with an inductance: the objective keeps ``piecewise_energy`` (its current's
    jumps need the states between the nodes), and the node-state entry refuses them."""
    import dataclasses

    from ptpopt.energy.integrate import piecewise_energy_at_nodes
    from ptpopt.optimize.double_trapezoid import search as search_module

    monkeypatch.setenv(_jit.JIT_ENV, "1")
    base = chain_factory(4, 5)
    robot = ptpopt.load_robot(
        base.source,
        drives={n: dataclasses.replace(d, inductance=2e-3) for n, d in base.drives.items()},
    )
    assert DriveArrays.of(robot).has_inductance
    assert not DriveArrays.of(base).has_inductance
    monkeypatch.setattr(
        search_module, "candidate_nodes", lambda *a: pytest.fail("fused path with an inductance")
    )
    (q0, q1), *_ = _moves(robot, 1, seed=2)
    problem = build_problem(robot, q0, q1)
    obj = BatchObjective(problem)
    E = obj(_candidates(problem, 5, seed=1), SEARCH_NODES)
    assert E.shape == (5,) and np.all(np.isfinite(E))
    q = np.zeros((1, 2, SEARCH_NODES, robot.n_joints))
    with pytest.raises(ValueError, match="inductance"):
        piecewise_energy_at_nodes(
            robot, np.ones((1, 2)), q, q, q, SEARCH_NODES, False, obj.drives, obj.model
        )
