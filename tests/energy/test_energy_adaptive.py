"""Every reported energy within 1e-6 of ``E_ref`` of the true integral (issue 13, defect 2).

The truth is an independent dense integration (``tests/independent.py``:
trapezoid rule with exact zero crossings of the linear interpolant, 4001 and
8001 samples per piece) Richardson-extrapolated; its own error is checked to
be far below the tolerance before it is used. The moves include near-zero
optimal energies: the arm mostly falls through the move (much power flows,
little is drawn), and tiny moves.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, seed, settings
from hypothesis import strategies as st

import ptpopt
from ptpopt.energy import energy
from ptpopt.optimize import DoubleTrapezoidOptions
from ptpopt.problem import build_problem

from ..independent import dense_energies

CONTRACT = 1e-6
"""Largest error of a reported energy, relative to the reference's energy."""

REPRO = ([0.6159633162234668, 1.3140487376752459], [-0.44070087361507193, 1.5111369375159214])
"""Issue 13's move (planar_2r, gravity): E_opt was reported 2.459e-5 J, true 1.713e-4 J
at the time; after the grid fix, 2.473e-5 J against a true 2.602e-5 J (positive
power of joint 2 inside one cell of the 33-point bracketing grid)."""

REPRO_OPTIMUM = (0.20840000998603725, 1.4447281781481682)
"""``(alpha, h1)`` of joint 2 that the optimiser returns for :data:`REPRO`."""


def truth(robot, traj, n=4001):
    """Richardson-extrapolated dense energy [J] and a bound on its own error [J]."""
    e1 = dense_energies(robot, traj, n=n)["per_motor"]
    e2 = dense_energies(robot, traj, n=2 * n - 1)["per_motor"]
    # trapezoid error ~ h^2: the extrapolation removes it; |e2 - e1| / 3 is e2's error
    return (4 * e2 - e1) / 3, abs(e2 - e1) / 3


def check_energies(robot, res, n=4001):
    """``energy_ref`` and ``energy_opt`` within CONTRACT * E_ref of the truth."""
    tol = CONTRACT * res.energy_ref
    for traj, reported in ((res.reference, res.energy_ref), (res.optimal, res.energy_opt)):
        true, own = truth(robot, traj, n)
        # the dense grid's error before extrapolation is the scale of what is left
        # after it (h^4 and the crossing cells' h^3): make sure it is far below tol
        assert own < 300 * tol, (own, tol)
        assert abs(reported - true) <= tol, (reported, true, (reported - true) / res.energy_ref)


def test_issue_13_reproduction(arm):
    """The issue's move: both energies to 1e-6 of E_ref, and the case is sensitive."""
    res = ptpopt.optimize(arm, *REPRO)
    check_energies(arm, res)
    assert res.energy_opt < 1e-4 * res.energy_ref  # a near-zero optimum
    # the optimum the search returns: the fixed rule (the inner loop's) misses the
    # positive power inside one grid cell, whatever the node count
    prob = build_problem(arm, *REPRO)
    traj = prob.trajectory(np.array([REPRO_OPTIMUM[0]]), np.array([REPRO_OPTIMUM[1]]))
    true, _ = truth(arm, traj)
    for m in (8, 16, 32):
        assert abs(energy(arm, traj, nodes=m, adaptive=False).total - true) > 1e-6
    for m in (4, 8, 16):
        bd = energy(arm, traj, nodes=m)
        assert abs(bd.total - true) <= CONTRACT * res.energy_ref
        assert bd.error_estimate is not None and bd.error_estimate < CONTRACT * res.energy_ref


def test_tolerance_is_absolute(arm):
    """``atol`` is in joules: a looser one is honoured and estimated, a tighter one costs more."""
    res = ptpopt.optimize(arm, [1.0, 0.5], [-1.0, -0.5], accel_fraction=0.5)
    true, _ = truth(arm, res.optimal)
    # (1e-11 J, not 1e-12: on a motion of ~1 J that is rounding level, where the
    # halving stops at MAX_DEPTH with an estimate a little above it)
    for atol in (1e-6, 1e-9, 1e-11):
        bd = energy(arm, res.optimal, atol=atol)
        assert abs(bd.total - true) <= max(atol, 1e-11)
        assert bd.error_estimate <= atol
    with pytest.raises(ptpopt.InvalidInputError):
        energy(arm, res.optimal, atol=-1.0)


@seed(13)  # the same examples every run (CI derandomises anyway)
@settings(
    max_examples=20,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much],
)
@given(
    bottleneck=st.integers(0, 1),
    log_big=st.floats(-3.0, np.log10(2.5)),
    ratio=st.floats(0.05, 0.9),
    signs=st.tuples(st.sampled_from([-1.0, 1.0]), st.sampled_from([-1.0, 1.0])),
    centre=st.tuples(st.floats(-1.5, 1.5), st.floats(-1.5, 1.5)),
    gravity=st.booleans(),
    f=st.floats(0.1, 0.5),
)
# falls: the arm mostly drops through the move (94 J flow, 0.12 J drawn)
@example(bottleneck=0, log_big=np.log10(2.0), ratio=0.5, signs=(-1.0, -1.0),
         centre=(0.0, 0.0), gravity=True, f=0.5)  # fmt: skip
# a tiny move under gravity: nearly all of the energy holds the arm
@example(bottleneck=1, log_big=-3.0, ratio=0.3, signs=(1.0, -1.0),
         centre=(0.8, -0.4), gravity=True, f=1 / 3)  # fmt: skip
def test_random_2r_moves(arm, arm_flat, bottleneck, log_big, ratio, signs, centre, gravity, f):
    robot = arm if gravity else arm_flat
    big = 10.0**log_big
    dq = np.zeros(2)
    dq[bottleneck] = signs[0] * big
    dq[1 - bottleneck] = signs[1] * ratio * big
    q0 = np.asarray(centre) - dq / 2
    res = ptpopt.optimize(robot, q0, q0 + dq, accel_fraction=f)
    check_energies(robot, res)


@seed(13)
@settings(
    max_examples=6, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    n=st.integers(3, 5),
    seed=st.integers(0, 10_000),
    log_scale=st.floats(-2.5, 0.0),
)
def test_random_chains(chain_factory, n, seed, log_scale):
    robot = chain_factory(n, seed % 7)
    rng = np.random.default_rng(seed)
    q0 = rng.uniform(-2.0, 2.0, n)
    q1 = np.clip(q0 + 10.0**log_scale * rng.uniform(-1.5, 1.5, n), -3.0, 3.0)
    # a short search (the final energies are what is tested, not the optimum)
    short = DoubleTrapezoidOptions(grid=(6, 5), sweeps=1, maxiter=30)
    res = ptpopt.optimize(robot, q0, q1, collision=False, law_options=short)
    check_energies(robot, res, n=2001)


def test_micro_joule_reference_is_as_accurate_relative_to_itself(arm):
    """dev/contract/fuzz.py #412: a near-tie move whose reference draws 1.46 uJ while
    far more power flows back and forth: the default tolerance (relative to
    sum_j ∫|P_j|) left E_ref 2.8e-6 of itself off; optimize() now asks every
    energy of a run to 1e-7 of E_ref in joules."""
    res = ptpopt.optimize(
        arm,
        [0.5227189354536654, -2.4334181843222846],
        [-1.772808352373096, -0.13789089660073683],
    )
    assert res.energy_ref < 1e-5
    check_energies(arm, res, n=16001)
